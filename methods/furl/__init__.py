"""FuRL: fuzzy VLM rewards from online-aligned projection heads, recomputed per sampled batch, plus relay RL."""

from __future__ import annotations

from methods.furl.config import FurlConfig


def __getattr__(name: str) -> type:
    """`Furl` on first use: its module imports torch, which registering and listing methods do without."""
    if name == "Furl":
        from methods.furl.method import Furl

        return Furl
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["Furl", "FurlConfig"]
