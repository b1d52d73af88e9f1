"""MVR's named variants as data (what each changes, the config values some set), apart from the method's torch code,
so that registering MVR imports no torch."""

from __future__ import annotations

from dataclasses import dataclass, replace

AZIMUTHS = (0, 90, 180, 270)
CLIP_BACKBONE = "clip:ViT-H-14/laion2b_s32b_b79k"


@dataclass(frozen=True)
class VariantSpec:
    """What a named variant changes relative to MVR as the paper defines it."""

    use_reg: bool = True
    objective: str = "matching"
    reference: bool = True
    attention: bool = False
    all_views: bool = False
    task_reward_scale: float = 1.0
    sparse_task_reward: bool = False
    n_views: int | None = None
    fixed_view: str | None = None
    hand_camera: bool = False
    backbone: str | None = None


_PAPER = VariantSpec()
VARIANT_SPECS: dict[str | None, VariantSpec] = {
    None: _PAPER,
    "no-reg": replace(_PAPER, use_reg=False),
    "no-reference": replace(_PAPER, reference=False),
    "direct": replace(_PAPER, objective="direct", use_reg=False),
    "clip": replace(_PAPER, backbone=CLIP_BACKBONE),
    **{f"views-{n}": replace(_PAPER, n_views=n) for n in (1, 2, 3, 4)},  # the first n of az000, az090, ...
    **{f"view-{a}": replace(_PAPER, fixed_view=f"az{a:03d}") for a in AZIMUTHS},
    "all-view": replace(_PAPER, all_views=True),
    "attention": replace(_PAPER, attention=True),
    "vlm-only": replace(_PAPER, task_reward_scale=0.0),
    "sparse": replace(_PAPER, sparse_task_reward=True),
    "hand-camera": replace(_PAPER, hand_camera=True),
    "no-reg-sparse": replace(_PAPER, use_reg=False, sparse_task_reward=True),
    "paper-literal": _PAPER,
    "paper-literal-sparse": replace(_PAPER, sparse_task_reward=True),
}
"""Each variant's changes, as data (the registration's variant names are this table's keys)."""
MVR_VARIANTS = tuple(k for k in VARIANT_SPECS if k is not None)

PAPER_LITERAL: dict[str, object] = {"mvr.temperature": 1.0, "mvr.score_scale": 1.0, "mvr.reward_clip": 0.0,
                                    "mvr.min_updates": 0, "mvr.max_epochs": 50}
"""The paper's text read literally (no tau, sigma(psi_i - psi_j), no clip, early stopping from the first epoch),
with the 50-epoch cap the harness used with it: MVR as the harness ran it before it took the code's calibration."""
MVR_PRESETS: dict[str, dict[str, object]] = {"paper-literal": PAPER_LITERAL, "paper-literal-sparse": PAPER_LITERAL}
"""Config values a variant sets (after the agent preset, before the budget, the file and ``--set``)."""


def variant_spec(variant: str | None) -> VariantSpec:
    """The changes a variant makes (the run config has checked the name against `MVR_VARIANTS`)."""
    return VARIANT_SPECS[variant]
