"""MVR: multi-view video reward shaping (paper section 4): r = r_task + w * r_VLM(s)."""

from __future__ import annotations

from methods.mvr.config import MvrConfig
from methods.mvr.variants import MVR_PRESETS, MVR_VARIANTS


def __getattr__(name: str) -> type:
    """`MVR` on first use: its module imports torch, which registering and listing methods do without."""
    if name == "MVR":
        from methods.mvr.method import MVR

        return MVR
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["MVR", "MVR_PRESETS", "MVR_VARIANTS", "MvrConfig"]
