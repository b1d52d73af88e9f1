"""The ``test`` encoder: a fixed random projection of a downsampled frame (no weights, no torch).

    e = W^T x,   x = frame[rows, cols, :] / 255 flattened (H, W, C order),   W ~ N(0, 1) / sqrt(len(x))

``rows``/``cols`` are the pixels at the centres of a ``grid`` x ``grid`` tiling of the frame
(``floor((i + 0.5) * H / grid)``), W is drawn once from ``numpy.random.default_rng(seed)``; the same frame
always gives the same embedding, on any machine. A test instrument for the observation plumbing, not a
visual representation.
"""

from __future__ import annotations

import numpy as np

from vlm.encoders.base import ImageEncoder, check_frames

GRID = 8
EMBED_DIM = 16
SEED = 0


def grid_indices(size: int, grid: int) -> np.ndarray:
    """The pixel index at the centre of each of ``grid`` equal bins of ``size`` pixels."""
    return ((np.arange(grid) + 0.5) * size / grid).astype(np.int64)


def projection(grid: int = GRID, embed_dim: int = EMBED_DIM, seed: int = SEED) -> np.ndarray:
    """The fixed matrix W, float32[grid * grid * 3, embed_dim]."""
    n = grid * grid * 3
    return (np.random.default_rng(seed).standard_normal((n, embed_dim)) / np.sqrt(n)).astype(np.float32)


class ProjectionEncoder(ImageEncoder):
    """Fixed random projection of a ``grid`` x ``grid`` sample of the frame (see the module docstring)."""

    name = "test"

    def __init__(self, grid: int = GRID, embed_dim: int = EMBED_DIM, seed: int = SEED) -> None:
        self.grid, self.embed_dim, self.seed = grid, embed_dim, seed
        self.matrix = projection(grid, embed_dim, seed)
        self.description = (f"test instrument: fixed random projection (seed {seed}) of a {grid}x{grid} sample "
                            f"of the frame, {embed_dim}-d; no weights")

    def encode(self, frames: np.ndarray) -> np.ndarray:
        check_frames(frames)
        h, w = frames.shape[1:3]
        sample = frames[:, grid_indices(h, self.grid)][:, :, grid_indices(w, self.grid)]
        x = sample.reshape(len(frames), -1).astype(np.float32) / 255.0
        return (x @ self.matrix).astype(np.float32)
