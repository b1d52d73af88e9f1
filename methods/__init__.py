"""Reward methods. ``METHODS`` maps a name to a RewardMethod class; ``VARIANTS`` lists each one's variants."""

from __future__ import annotations

from harness.registry import Registry, UnknownNameError
from methods.base import Episode, RewardMethod, Segment, UpdateReport
from methods.mvr import MVR, MVR_VARIANTS
from methods.task_only import TaskOnly

METHODS: Registry[type[RewardMethod]] = Registry("method")
VARIANTS: dict[str, tuple[str, ...]] = {}

METHODS.register("task-only", TaskOnly, "TQC/SAC on the task reward only (no VLM, no rendering)")
VARIANTS["task-only"] = ("sparse",)
METHODS.register("mvr", MVR, "MVR: state relevance from multi-view video comparisons, r = r_task + w*r_VLM")
VARIANTS["mvr"] = MVR_VARIANTS


def check_variant(method: str, variant: str | None) -> None:
    """Fail with the valid variants when ``variant`` is not one of ``method``'s."""
    METHODS.get(method)
    if variant is not None and variant not in VARIANTS.get(method, ()):
        raise UnknownNameError(f"variant of method {method!r},", variant, list(VARIANTS.get(method, ())))


__all__ = ["METHODS", "VARIANTS", "Episode", "RewardMethod", "Segment", "UpdateReport", "check_variant"]
