"""MVR: multi-view video reward shaping (paper section 4): r = r_task + w * r_VLM(s)."""

from methods.mvr.config import MvrConfig
from methods.mvr.method import MVR, MVR_PRESETS, MVR_VARIANTS

__all__ = ["MVR", "MVR_PRESETS", "MVR_VARIANTS", "MvrConfig"]
