"""RoboCLIP: the episode video's similarity to the prompt at the final transition (adapted and original)."""

from methods.roboclip.method import ROBOCLIP_VARIANTS, RoboClip

__all__ = ["ROBOCLIP_VARIANTS", "RoboClip"]
