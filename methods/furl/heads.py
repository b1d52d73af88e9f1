"""FuRL's projection heads over frozen VLM embeddings, its fuzzy VLM reward and its two alignment losses.

Facts from FuRL (fuyw/FuRL, models/projection.py): an image head and a text head, each
Dense(256) -> ReLU -> Dense(64), over the frozen embeddings; r_vlm = cos(head_img(image), head_txt(text)).

- Before the first success (``loss_before_success``): frames i, j whose L2 distances to the goal
  embedding satisfy d_i < d_j - l2_margin should have c_i > c_j + margin:
  L = mean_i sum_j mask_ij * relu(margin - (c_i - c_j)), mask_ij = [d_i - d_j < -l2_margin].
- After it (``loss_after_success``), with c_pos, c_lag (the positive 'gap' steps earlier) and c_neg (a
  frame of a failed episode): L = mean([c_neg - c_pos + margin > 0] * (c_neg - c_pos))
  + mean([c_lag - c_pos + margin > 0] * (c_lag - c_pos)). As in FuRL's code the masked terms are the raw
  differences (the margin only selects the pairs), and both orderings are against c_pos.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F  # noqa: N812
from torch import nn

from methods.common import NumpyMLP


def _head(in_dim: int, hidden: int, out_dim: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(in_dim, hidden), nn.ReLU(), nn.Linear(hidden, out_dim))


class ProjectionHeads(nn.Module):
    """Image and text heads: frozen embeddings [.., D] -> projections [.., out_dim]."""

    def __init__(self, embed_dim: int, hidden: int = 256, out_dim: int = 64) -> None:
        super().__init__()
        self.image = _head(embed_dim, hidden, out_dim)
        self.text = _head(embed_dim, hidden, out_dim)

    def cosine(self, image_emb: torch.Tensor, text_emb: torch.Tensor) -> torch.Tensor:
        """cos(head_img(image_emb), head_txt(text_emb)) per image row: the fuzzy VLM reward."""
        return F.cosine_similarity(self.image(image_emb), self.text(text_emb).expand(len(image_emb), -1), dim=-1)


def loss_before_success(cos: torch.Tensor, dist: torch.Tensor, margin: float, l2_margin: float) -> torch.Tensor:
    """FuRL's pairwise ranking by goal distance: mean_i sum_j [d_i - d_j < -l2_margin] relu(margin - (c_i - c_j))."""
    mask = ((dist[:, None] - dist[None, :]) < -l2_margin).to(cos.dtype)
    delta = cos[:, None] - cos[None, :]
    return (F.relu(margin - delta) * mask).sum(-1).mean()


def loss_after_success(pos: torch.Tensor, lag: torch.Tensor, neg: torch.Tensor, margin: float) -> torch.Tensor:
    """FuRL's cos(pos) > cos(lag) and cos(pos) > cos(neg) terms, masked by the margin (see the module docstring)."""
    neg_term = ((neg - pos + margin) > 0).to(pos.dtype) * (neg - pos)
    lag_term = ((lag - pos + margin) > 0).to(pos.dtype) * (lag - pos)
    return lag_term.mean() + neg_term.mean()


class NumpyHeads:
    """A frozen numpy copy of the heads with the text projection precomputed: reward(image_emb [B, D]) -> [B]."""

    def __init__(self, heads: ProjectionHeads, text_emb: np.ndarray) -> None:
        self.image = NumpyMLP(heads.image)
        with torch.no_grad():
            t = heads.text(torch.from_numpy(np.asarray(text_emb, np.float32)[None]))[0].numpy()
        self.text = (t / max(float(np.linalg.norm(t)), 1e-8)).astype(np.float32)

    def reward(self, image_emb: np.ndarray) -> np.ndarray:
        p = self.image(image_emb)
        return ((p @ self.text) / np.maximum(np.linalg.norm(p, axis=-1), 1e-8)).astype(np.float32)
