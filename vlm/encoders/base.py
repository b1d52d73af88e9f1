"""The frozen image encoder interface of visual observations: uint8 frames in, float32 embeddings out."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np


def check_frames(frames: np.ndarray) -> None:
    """Raise unless ``frames`` is uint8[B, H, W, 3]."""
    if frames.ndim != 4 or frames.shape[-1] != 3:
        raise ValueError(f"expected frames uint8[B, H, W, 3], got shape {tuple(frames.shape)}")
    if frames.dtype != np.uint8:
        raise ValueError(f"expected uint8 frames, got {frames.dtype}")


class ImageEncoder(ABC):
    """A frozen image encoder: ``encode(uint8[B, H, W, 3]) -> float32[B, embed_dim]``, deterministic."""

    name: str = ""
    """Registry name (``test``, ``r3m-18``, ``clip:<model>/<tag>``)."""
    description: str = ""
    """One line for ``harness list encoders``."""
    embed_dim: int = 0
    """Embedding width D appended to the state vector."""
    image_size: int = 224
    """Square frame size the model consumes without resizing (render at this size to skip it)."""
    weights: str = "none"
    """Where the weights came from: a path, ``random`` (benchmarks, tests) or ``none`` (no weights needed)."""

    @abstractmethod
    def encode(self, frames: np.ndarray) -> np.ndarray:
        """uint8[B, H, W, 3] -> float32[B, embed_dim], one batch."""

    def info(self) -> dict[str, Any]:
        """What a run records about its encoder (meta.json's ``observation.visual``)."""
        return {"encoder": self.name, "description": self.description, "embed_dim": self.embed_dim,
                "image_size": self.image_size, "weights": self.weights}

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.name}: {self.description}>"
