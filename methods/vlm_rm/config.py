"""VLM-RM's config section (``vlm_rm.*``), a docstring per field."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

from core.config import in_range, non_negative, positive
from core.identity_fields import ALWAYS, since
from methods.state_fit import StateModelFit

VLM_RM_VARIANTS = ("vlm-only",)
"""vlm-only: r = w * f(s) without the task reward, VLM-RM's own reward."""


@dataclass(frozen=True)
class VlmRmConfig(StateModelFit):
    """VLM-RM (Rocamonde et al.) as the MVR paper ran it: CLIP rewards fitted by a state model, on TQC."""

    SECTION: ClassVar[str] = "vlm_rm"

    weight: float = field(default=1.0, metadata=ALWAYS)
    """w in r = r_task + w * f_VLM-RM(s): 1, as MVR's code adds its fitted CLIP score unscaled
    (``reward_models/per_step_fitting_base_model.py``); a real CLIP cosine spreads a few hundredths, so MVR's 0.1
    would leave a few thousandths a step."""
    alpha: float = field(default=0.5, metadata=ALWAYS)
    """Goal-baseline regularisation alpha in [0, 1] (0: the plain CLIP cosine; 0.5 in the VLM-RM repository)."""
    target_prompts: str = field(default="", metadata=ALWAYS)
    """Target prompts separated by '|' (empty: the task's prompt)."""
    baseline_prompts: str = field(default="", metadata=ALWAYS)
    """Baseline prompts separated by '|' (empty: the suite's, 'a humanoid robot' or 'a robot gripper')."""
    view: str = field(default="", metadata=ALWAYS)
    """Camera view to film (empty: the task's single view, cam_default for humanoid, corner2 for CW10)."""
    render_every: int = field(default=9, metadata=ALWAYS)
    """Film one of every this many finished episodes (MVR's T_render)."""
    frame_stride: int = field(default=8, metadata=ALWAYS)
    """Steps between the filmed frames of an episode (8: MVR's budget of 8 frames per 64 steps)."""
    min_frames: int = field(default=16, metadata=ALWAYS)
    """Frames the dataset must hold before the first fit."""
    standardize_targets: bool = field(default=True, metadata=since(False))
    """Fit f to the scores' z-scores and map back (f stays in score units): at a real CLIP's range (cosines a few
    hundredths apart) a raw MSE fit stops once it has the mean; False: the raw fit (the harness before 2026-12-21)."""

    def validate(self) -> None:
        self.validate_fit("min_frames")
        positive(self, "render_every", "frame_stride")
        in_range(self, "alpha", 0.0, 1.0)
        non_negative(self, "weight")
