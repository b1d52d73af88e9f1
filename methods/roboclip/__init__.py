"""RoboCLIP: the episode video's similarity to the prompt at the final transition (adapted and original)."""

from __future__ import annotations

from methods.roboclip.config import ROBOCLIP_VARIANTS, RoboclipConfig, roboclip_agent


def __getattr__(name: str) -> type:
    """`RoboClip` on first use: its module imports torch, which registering and listing methods do without."""
    if name == "RoboClip":
        from methods.roboclip.method import RoboClip

        return RoboClip
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["ROBOCLIP_VARIANTS", "RoboClip", "RoboclipConfig", "roboclip_agent"]
