"""FuRL: fuzzy VLM rewards from online-aligned projection heads, recomputed per sampled batch, plus relay RL."""

from methods.furl.config import FurlConfig
from methods.furl.method import Furl

__all__ = ["Furl", "FurlConfig"]
