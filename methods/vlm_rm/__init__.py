"""VLM-RM as the MVR paper compares it: CLIP goal-baseline rewards on filmed frames, a state model, TQC."""

from __future__ import annotations

from methods.vlm_rm.config import VLM_RM_VARIANTS, VlmRmConfig


def __getattr__(name: str) -> type:
    """`VlmRm` on first use: its module imports torch, which registering and listing methods do without."""
    if name == "VlmRm":
        from methods.vlm_rm.method import VlmRm

        return VlmRm
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["VLM_RM_VARIANTS", "VlmRm", "VlmRmConfig"]
