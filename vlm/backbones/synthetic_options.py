"""The synthetic backbone's options section (``synthetic.*``): view bias, noise, score units and progress source.

The fields moved here from the shared ``vlm`` section (``vlm.synthetic_bias`` ... ``vlm.synthetic_progress``); they
enter a run's identity under those old keys with their old rules (`core.identity_fields.moved`), so every run id
holds and configs, ``--set`` and stored runs naming the old keys still read. No torch: listing backbones imports it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

from core.config import ConfigError, at_most, non_negative, positive_number
from core.identity_fields import ALWAYS, moved, since

VLM_OFFSET = 0.20
"""Default score of a segment with no progress: a cosine where ViCLIP's and CLIP's video/image-text similarities
of a scene and its prompt lie (about 0.15-0.35; their contrastive logit scale is 100, so 0.04 apart is already
e^4 = 55:1 odds)."""
VLM_SPAN = 0.04
"""Default score added by full progress: the few hundredths by which a real VLM's cosine separates a failed from
a successful clip."""
CLIP_ANGLE = 90.0
"""Default angle (degrees) the clip embeddings turn from no to full progress, orthogonal to the text."""
SYNTHETIC_PROGRESS = ("task", "null")
"""``synthetic.progress`` choices: the task's ground-truth progress, or U(0, 1) per segment (a null VLM)."""
SYNTHETIC_ONLY = ("vlm.backbone", "synthetic")
"""The condition of the instrument's later options: they enter a run's identity only on synthetic runs."""


@dataclass(frozen=True)
class SyntheticOptions:
    """Options of the synthetic backbone (a test instrument, not a VLM); before: ``vlm.synthetic_<field>``."""

    SECTION: ClassVar[str] = "synthetic"

    bias: str = field(default="", metadata=moved("vlm.synthetic_bias", ALWAYS))
    """Per-view score bias in score (cosine) units, e.g. ``az000=0.012,az180=-0.004``."""
    noise: float = field(default=0.0, metadata=moved("vlm.synthetic_noise", ALWAYS))
    """Standard deviation of the Gaussian score noise, in score units."""
    offset: float = field(default=VLM_OFFSET, metadata=moved("vlm.synthetic_offset", since(0.0, when=SYNTHETIC_ONLY)))
    """The score of no progress (0.20: a real video-text cosine; 0: the 0..1 instrument)."""
    span: float = field(default=VLM_SPAN, metadata=moved("vlm.synthetic_span", since(1.0, when=SYNTHETIC_ONLY)))
    """The score full progress adds (0.04: a real VLM's few hundredths; 1: the 0..1 instrument)."""
    clip_angle: float = field(default=CLIP_ANGLE,
                              metadata=moved("vlm.synthetic_clip_angle", since(0.0, when=SYNTHETIC_ONLY)))
    """Degrees its clip embeddings turn from no to full progress, orthogonally to the text, so clip-to-clip cosines
    follow content as a real VLM's do (0: the 0..1 instrument's embedding)."""
    progress: str = field(default="task", metadata=moved("vlm.synthetic_progress", ALWAYS))
    """``task`` (the task's ground-truth progress, CW10's oracle) or ``null`` (U(0, 1) per segment, independent of
    the states: a VLM that knows nothing)."""

    def validate(self) -> None:
        non_negative(self, "noise", "clip_angle")
        positive_number(self, "span")
        at_most(self, 360, "clip_angle")
        parse_view_bias(self.bias)
        if self.progress not in SYNTHETIC_PROGRESS:
            raise ConfigError(f"{self.SECTION}.progress must be one of {', '.join(SYNTHETIC_PROGRESS)}, "
                              f"got {self.progress!r}")

    def factory_options(self, seed: int) -> dict[str, Any]:
        """The `SyntheticBackbone` keyword options these give a run of seed ``seed`` (its noise generator's)."""
        return {"view_bias": parse_view_bias(self.bias), "noise": self.noise, "seed": seed,
                "null": self.progress == "null", "offset": self.offset, "scale": self.span,
                "clip_angle": self.clip_angle}


def parse_view_bias(text: str) -> dict[str, float]:
    """``"az180=0.3,az000=-0.1"`` -> ``{"az180": 0.3, "az000": -0.1}`` (``synthetic.bias``, the bias per view)."""
    out: dict[str, float] = {}
    for item in filter(None, (t.strip() for t in text.split(","))):
        view, sep, value = item.partition("=")
        try:
            bias = float(value)
        except ValueError:
            bias = math.nan
        if not sep or not view.strip() or not math.isfinite(bias):
            raise ConfigError(f"{SyntheticOptions.SECTION}.bias expects view=value pairs with finite values, e.g. "
                              f"az180=0.3,az000=-0.1; got {item!r}")
        out[view.strip()] = bias
    return out
