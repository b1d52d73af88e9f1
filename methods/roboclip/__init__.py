"""RoboCLIP: the episode video's similarity to the prompt at the final transition (adapted and original)."""

from methods.roboclip.config import RoboclipConfig
from methods.roboclip.method import ROBOCLIP_VARIANTS, RoboClip, roboclip_agent

__all__ = ["ROBOCLIP_VARIANTS", "RoboClip", "RoboclipConfig", "roboclip_agent"]
