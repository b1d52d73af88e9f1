"""Reward methods. ``METHODS`` maps a name to a RewardMethod class; ``VARIANTS`` lists each one's variants."""

from __future__ import annotations

from harness.registry import Registry, UnknownNameError
from methods.base import Episode, RewardMethod, Segment, UpdateReport
from methods.furl import Furl
from methods.mvr import MVR, MVR_VARIANTS
from methods.roboclip import ROBOCLIP_VARIANTS, RoboClip
from methods.task_only import TaskOnly
from methods.vlm_rm import VLM_RM_VARIANTS, VlmRm

METHODS: Registry[type[RewardMethod]] = Registry("method")
VARIANTS: dict[str, tuple[str, ...]] = {}

METHODS.register("task-only", TaskOnly, "TQC/SAC on the task reward only (no VLM, no rendering)")
VARIANTS["task-only"] = ("sparse",)
METHODS.register("mvr", MVR, "MVR: state relevance from multi-view video comparisons, r = r_task + w*r_VLM")
VARIANTS["mvr"] = MVR_VARIANTS
METHODS.register("vlm-rm", VlmRm, "VLM-RM: CLIP goal-baseline rewards of filmed frames fitted by a state model, "
                 "r = r_task + w*f(s)")
VARIANTS["vlm-rm"] = VLM_RM_VARIANTS
METHODS.register("roboclip", RoboClip, "RoboCLIP: episode video-prompt similarity added at the final transition "
                 "(adapted: ViCLIP+TQC, the default; original: S3D+PPO)")
VARIANTS["roboclip"] = ROBOCLIP_VARIANTS
METHODS.register("furl", Furl, "FuRL: projection heads aligned online, (success-1) + rho*r_vlm per sampled batch, "
                 "relay RL")
VARIANTS["furl"] = ()


def check_variant(method: str, variant: str | None) -> None:
    """Fail with the valid variants when ``variant`` is not one of ``method``'s."""
    METHODS.get(method)
    if variant is not None and variant not in VARIANTS.get(method, ()):
        raise UnknownNameError(f"variant of method {method!r},", variant, list(VARIANTS.get(method, ())))


__all__ = ["METHODS", "VARIANTS", "Episode", "RewardMethod", "Segment", "UpdateReport", "check_variant"]
