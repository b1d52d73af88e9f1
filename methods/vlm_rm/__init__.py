"""VLM-RM as the MVR paper compares it: CLIP goal-baseline rewards on filmed frames, a state model, TQC."""

from methods.vlm_rm.config import VlmRmConfig
from methods.vlm_rm.method import VLM_RM_VARIANTS, VlmRm

__all__ = ["VLM_RM_VARIANTS", "VlmRm", "VlmRmConfig"]
