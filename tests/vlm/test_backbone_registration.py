"""A backbone is one registration with its own options section: a toy one joins every run's config and the scorer
without the run's code naming it; the synthetic instrument's options live in its section, read under old keys too."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
import pytest

from core.config import ConfigError, positive_number, to_dict
from core.config_sections import SECTIONS
from core.identity_fields import since
from methods.base import Episode
from runtime.config import RunConfig, all_keys, from_dict, resolve_config
from runtime.runs import config_digest, identity
from runtime.video import VideoScorer
from tasks import get_task
from vlm.backbones import (
    BACKBONES,
    backbone_options,
    backbone_sections,
    options_section,
    register_backbone,
    unregister_backbone,
)
from vlm.backbones.base import VideoTextBackbone
from vlm.backbones.synthetic_options import SyntheticOptions

DEFAULT_DIGEST = "42742f6d29d7ab6008f79740bee48e606886a48099a390a2278ae8d4bdcb81f0"
"""The default run's digest (`tests.runtime.test_identity_fields.GOLDEN`)."""


@dataclass(frozen=True)
class ToyOptions:
    """The toy backbone's options: one gain on its scores."""

    SECTION: ClassVar[str] = "toyvlm"

    gain: float = field(default=1.0, metadata=since(1.0, when=("vlm.backbone", "toyvlm")))
    """Factor on every score."""

    def validate(self) -> None:
        positive_number(self, "gain")


class ToyBackbone(VideoTextBackbone):
    """Scores states: ``gain`` times each segment's mean state, embedded on the unit circle."""

    name = "toyvlm"
    scores_states = True
    needs_frames = False
    frames_per_clip = 0
    image_size = 0
    embed_dim = 2

    def __init__(self, gain: float) -> None:
        super().__init__()
        self.gain = gain

    def encode_states(self, states: np.ndarray, views: str | Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
        score = self.gain * np.asarray(states, np.float64).mean(axis=(1, 2))
        return np.stack([np.cos(score), np.sin(score)], axis=1).astype(np.float32), score.astype(np.float32)

    def encode_video(self, frames: np.ndarray) -> np.ndarray:
        raise TypeError("the toy scores states")

    def encode_text(self, texts: Sequence[str]) -> np.ndarray:
        return np.tile(np.array([[1.0, 0.0]], np.float32), (len(texts), 1))


def make_toy(*, device: str = "cpu", batch_size: int = 32, weights: str | None = None, task: Any = None,
             gain: float = 1.0) -> ToyBackbone:
    """The toy's factory: the registry's usual arguments, and its one option."""
    return ToyBackbone(gain)


@pytest.fixture
def toy() -> Iterator[str]:
    """The toy backbone registered for one test, then removed with its section."""
    register_backbone("toyvlm", make_toy, "a toy that scores states", options=ToyOptions)
    try:
        yield "toyvlm"
    finally:
        unregister_backbone("toyvlm")


def test_a_toy_backbone_brings_its_own_section_to_every_run(toy: str) -> None:
    assert SECTIONS.get("toyvlm").owner == "backbone 'toyvlm'" and options_section(toy) == "toyvlm"
    assert "toyvlm" in backbone_sections()
    assert "toyvlm.gain" in [k for k, _, _, _ in all_keys()]  # what `harness config` lists
    cfg = resolve_config({"method": "mvr", "vlm.backbone": "toyvlm", "toyvlm.gain": 2.0})
    assert cfg.section("toyvlm") == ToyOptions(gain=2.0) and backbone_options(toy, cfg) == {"gain": 2.0}
    scorer = VideoScorer(cfg, get_task("cw10", "push"), toy, None, length=4, stride=4)
    assert isinstance(scorer.backbone, ToyBackbone) and scorer.backbone.gain == 2.0 and scorer.text is None
    obs = np.random.default_rng(0).uniform(-1, 1, (12, 39)).astype(np.float32)
    ep = Episode(index=0, env_rank=0, observations=obs, task_rewards=np.zeros(12, np.float32),
                 successes=np.zeros(12, np.float32))
    segments = scorer.score_episode(ep, ["az000", "az090"])
    assert [(s.view, s.start) for s in segments] == [(v, t) for v in ("az000", "az090") for t in (0, 4, 8)]
    np.testing.assert_allclose([s.score for s in segments[:3]], 2.0 * obs.reshape(3, 4, 39).mean(axis=(1, 2)),
                               rtol=1e-5)
    assert scorer.frames_rendered == 0 and scorer.clips_encoded == 0  # nothing rendered nor encoded from frames
    # its option enters only its own runs' ids, away from its default; every other run keeps its id
    assert config_digest(resolve_config({})) == DEFAULT_DIGEST
    assert identity(to_dict(cfg))["toyvlm.gain"] == 2.0
    assert "toyvlm.gain" not in identity(to_dict(resolve_config({"method": "mvr", "toyvlm.gain": 2.0})))
    with pytest.raises(ConfigError, match=r"toyvlm\.gain must be > 0"):
        resolve_config({"method": "mvr", "vlm.backbone": "toyvlm", "toyvlm.gain": 0.0})


def test_the_sweep_knows_a_registered_backbones_keys(toy: str) -> None:
    from harness.sweep.values import canonical

    assert canonical("toyvlm.gain", "2") == 2.0


def test_unregistering_removes_the_backbone_and_its_section() -> None:
    register_backbone("toyvlm", make_toy, options=ToyOptions)
    unregister_backbone("toyvlm")
    assert "toyvlm" not in BACKBONES and "toyvlm" not in SECTIONS and options_section("toyvlm") is None
    assert "toyvlm.gain" not in [k for k, _, _, _ in all_keys()]
    with pytest.raises(ConfigError, match="unknown backbone 'toyvlm'"):
        resolve_config({"method": "mvr", "vlm.backbone": "toyvlm"})


def test_a_taken_section_or_name_fails_and_registers_nothing() -> None:
    @dataclass(frozen=True)
    class Clash:
        SECTION: ClassVar[str] = "synthetic"

    with pytest.raises(ValueError, match="already registered by backbone 'synthetic'"):
        register_backbone("clash", make_toy, options=Clash)
    assert "clash" not in BACKBONES
    with pytest.raises(ValueError, match="backbone 'synthetic' is already registered"):
        register_backbone("synthetic", make_toy, options=ToyOptions)
    assert "toyvlm" not in SECTIONS


OLD_KEYS = {"vlm.synthetic_bias": ("bias", "az180=0.1"), "vlm.synthetic_noise": ("noise", 0.1),
            "vlm.synthetic_offset": ("offset", 0.1), "vlm.synthetic_span": ("span", 0.5),
            "vlm.synthetic_clip_angle": ("clip_angle", 45.0), "vlm.synthetic_progress": ("progress", "null")}
"""Each key the synthetic instrument's options had in the vlm section -> its field in ``synthetic.*``, a value that
enters the run's id (away from the field's legacy value)."""


@pytest.mark.parametrize("old", list(OLD_KEYS))
def test_the_old_synthetic_keys_read_as_the_section_and_keep_the_ids(old: str) -> None:
    name, value = OLD_KEYS[old]
    base = {"method": "mvr", "vlm.backbone": "synthetic"}
    by_old, by_new = resolve_config({**base, old: value}), resolve_config({**base, f"synthetic.{name}": value})
    assert getattr(by_old.synthetic, name) == value and by_old == by_new
    assert old in identity(to_dict(by_new)) and f"synthetic.{name}" not in identity(to_dict(by_new))
    stored = to_dict(by_new)  # a run stored before the move: every option under the vlm section's old key
    stored["vlm"].update({f"synthetic_{k}": v for k, v in stored.pop("synthetic").items()})
    assert stored["vlm"][old.split(".")[1]] == value
    assert from_dict(stored) == by_new and config_digest(stored) == config_digest(by_new)


@pytest.mark.parametrize("key,value,message", [
    ("synthetic.noise", -1.0, "synthetic.noise must be >= 0, got -1.0"),
    ("vlm.synthetic_noise", float("nan"), "synthetic.noise must be a finite number"),
    ("synthetic.span", 0.0, "synthetic.span must be > 0"),
    ("vlm.synthetic_clip_angle", 400.0, "synthetic.clip_angle must be at most 360"),
    ("synthetic.bias", "az180", "synthetic.bias expects view=value pairs"),
    ("synthetic.progress", "oracle", "synthetic.progress must be one of task, null, got 'oracle'"),
])
def test_bad_synthetic_values_fail_naming_the_key(key: str, value: Any, message: str) -> None:
    with pytest.raises(ConfigError) as err:
        resolve_config({"method": "mvr", "vlm.backbone": "synthetic", key: value})
    assert message in str(err.value)


def test_the_synthetic_section_gives_the_instruments_options() -> None:
    cfg = resolve_config({"method": "mvr", "vlm.backbone": "synthetic", "seed": 7, "synthetic.bias": "az000=0.3",
                          "synthetic.progress": "null"})
    assert backbone_options("synthetic", cfg) == {"view_bias": {"az000": 0.3}, "noise": 0.0, "seed": 7, "null": True,
                                                  "offset": 0.20, "scale": 0.04, "clip_angle": 90.0}
    assert backbone_options("viclip-l", cfg) == {} and options_section("synthetic") == SyntheticOptions.SECTION
    bare = backbone_options("synthetic", RunConfig())  # a config built without the section: its defaults
    assert bare == SyntheticOptions().factory_options(0) and bare["null"] is False and bare["seed"] == 0


def test_listing_backbones_imports_no_torch() -> None:
    code = "import sys, vlm.backbones, runtime.config; assert 'torch' not in sys.modules, 'torch imported'"
    subprocess.run([sys.executable, "-c", code], check=True)
