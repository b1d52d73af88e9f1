"""VLM-RM's goal-baseline regularised CLIP reward (Rocamonde et al. 2024, AlignmentResearch/vlmrm).

g: mean of the L2-normalised target-prompt embeddings, b: the same for the baseline prompts, d = g - b,
P = alpha * d d^T / |d|^2 + (1 - alpha) * I and R(x) = 1 - |(x_hat - g) P|^2 / 2 with x_hat = x / |x|.
alpha = 0 gives 1 - |x_hat - g|^2 / 2 = <x_hat, g> for a unit g (the plain CLIP cosine); alpha = 1 keeps only
the component of x_hat - g along d, so R depends on the image only through <x_hat, d>.
"""

from __future__ import annotations

import numpy as np


def _unit_rows(x: np.ndarray) -> np.ndarray:
    x = np.atleast_2d(np.asarray(x, np.float64))
    return x / np.maximum(np.linalg.norm(x, axis=-1, keepdims=True), 1e-12)


class GoalBaselineReward:
    """R(x) = 1 - |(x_hat - g) P|^2 / 2 for image embeddings x [B, D] (see the module docstring)."""

    def __init__(self, target: np.ndarray, baseline: np.ndarray, alpha: float) -> None:
        if not 0.0 <= alpha <= 1.0:
            raise ValueError(f"alpha must be in [0, 1], got {alpha}")
        self.alpha = float(alpha)
        # as the VLM-RM code: the mean of normalised prompt embeddings, not re-normalised
        self.goal = _unit_rows(target).mean(0)
        self.baseline = _unit_rows(baseline).mean(0)
        self.direction = self.goal - self.baseline
        dim = len(self.goal)
        norm2 = float(self.direction @ self.direction)
        # identical target and baseline embeddings (e.g. the synthetic backbone's) leave no direction: P = I
        line = np.outer(self.direction, self.direction) / norm2 if norm2 > 1e-12 else np.eye(dim)
        self.projection = self.alpha * line + (1.0 - self.alpha) * np.eye(dim)

    def __call__(self, embeddings: np.ndarray) -> np.ndarray:
        y = (_unit_rows(embeddings) - self.goal) @ self.projection
        return (1.0 - 0.5 * np.einsum("ij,ij->i", y, y)).astype(np.float32)
