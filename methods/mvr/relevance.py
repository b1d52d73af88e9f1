"""The MVR state-relevance model f(s) = <g_rel, g_state(s)> and its losses (paper §4.1, eqs. 3-4).

g_state: Linear(obs, 512) -> ReLU -> Linear(512, 512) -> L2-normalise; g_rel: a learnable 512-vector
(Kaiming-uniform), normalised; so f is a cosine in [-1, 1]. Training runs in torch; the per-step
reward uses `NumpyRelevance`, a copy of the weights evaluated with numpy (no torch call per env step).
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F  # noqa: N812
from torch import nn

from methods.common import NumpyMLP


class RelevanceModel(nn.Module):
    """f(s) = <normalize(g_rel), normalize(g_state(s))>, with optional attention pooling over a segment."""

    def __init__(self, obs_dim: int, hidden: int = 512, embed_dim: int = 512, attention: bool = False) -> None:
        super().__init__()
        self.g_state = nn.Sequential(nn.Linear(obs_dim, hidden), nn.ReLU(), nn.Linear(hidden, embed_dim))
        self.g_rel = nn.Parameter(torch.empty(1, embed_dim))
        nn.init.kaiming_uniform_(self.g_rel, a=5**0.5)
        # attention pooling (the `attention` ablation): a score per state, softmax over the segment
        self.attn = nn.Linear(embed_dim, 1) if attention else None

    def embed(self, states: torch.Tensor) -> torch.Tensor:
        """L2-normalised state embeddings g_state(s): [..., obs_dim] -> [..., embed_dim]."""
        return F.normalize(self.g_state(states), dim=-1)

    def relevance_from_embedding(self, emb: torch.Tensor) -> torch.Tensor:
        return emb @ F.normalize(self.g_rel[0], dim=0)

    def forward(self, states: torch.Tensor) -> torch.Tensor:
        """f(s) in [-1, 1]: [..., obs_dim] -> [...]."""
        return self.relevance_from_embedding(self.embed(states))

    def pool(self, emb: torch.Tensor) -> torch.Tensor:
        """Weights over the time axis of segments [B, T, D] -> [B, T]: uniform (temporal mean) or attention."""
        if self.attn is None:
            return torch.full(emb.shape[:2], 1.0 / emb.shape[1], dtype=emb.dtype, device=emb.device)
        return torch.softmax(self.attn(emb).squeeze(-1), dim=1)

    def segment_summary(self, segments: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(pooled f [B], pooled embedding g-bar [B, D]) of segments [B, T, obs_dim]; g-bar is not re-normalised."""
        emb = self.embed(segments)
        w = self.pool(emb)
        f = self.relevance_from_embedding(emb)
        return (w * f).sum(1), (w.unsqueeze(-1) * emb).sum(1)


def matching_loss(f_i: torch.Tensor, f_j: torch.Tensor, psi_i: torch.Tensor, psi_j: torch.Tensor,
                  score_scale: float = 1.0, temperature: float = 1.0) -> torch.Tensor:
    """Eq. (3) (``eq:matching``): cross-entropy of h_state = sigma((f_i - f_j) / tau) against the soft target
    h_vid = sigma(score_scale * (psi_i - psi_j)).

    ``f_*`` are the segments' mean relevances. The paper's text is score_scale = tau = 1; MVR's code uses
    score_scale 100 (the VLM's logit scale: cosines that differ by hundredths) and tau = 0.1 (f is a cosine in
    [-1, 1], so without it the logits span only +-2). Computed with log-sigmoids for stability:
    -h log sigma(d) - (1 - h) log sigma(-d), d = (f_i - f_j) / tau.
    """
    h_vid = torch.sigmoid(score_scale * (psi_i - psi_j))
    d = (f_i - f_j) / temperature
    return -(h_vid * F.logsigmoid(d) + (1 - h_vid) * F.logsigmoid(-d)).mean()


def regularisation_loss(vid_i: torch.Tensor, vid_j: torch.Tensor, gbar_i: torch.Tensor,
                        gbar_j: torch.Tensor) -> torch.Tensor:
    """Eq. (4) (``eq:reg``): | cos(video_i, video_j) - <g-bar_i, g-bar_j> | over pairs (video embeddings normalised)."""
    psi = (F.normalize(vid_i, dim=-1) * F.normalize(vid_j, dim=-1)).sum(-1)
    return (psi - (gbar_i * gbar_j).sum(-1)).abs().mean()


def direct_loss(f: torch.Tensor, psi: torch.Tensor) -> torch.Tensor:
    """The `direct` ablation: regress the segment's mean relevance on its similarity score (MSE)."""
    return F.mse_loss(f, psi)


class NumpyRelevance:
    """A frozen numpy copy of a RelevanceModel's f, for cheap per-step and relabeling evaluation."""

    def __init__(self, model: RelevanceModel) -> None:
        self.g_state = NumpyMLP(model.g_state)
        p = model.g_rel.detach().cpu().numpy()[0].astype(np.float64)
        self.p = (p / np.linalg.norm(p)).astype(np.float32)

    def __call__(self, states: np.ndarray) -> np.ndarray:
        e = self.g_state(states)
        norm = np.sqrt(np.einsum("ij,ij->i", e, e, dtype=np.float32))
        return (e @ self.p) / np.maximum(norm, 1e-12)
