"""The synthetic backbone: a test instrument, NOT a vision-language model.

It never looks at frames. Its score of a segment is computed from the segment's *states* with a
task-supplied ground-truth progress function (``TaskSpec.progress``), plus a configurable bias per view
and Gaussian noise from its own seeded generator:

    score = offset + scale * mean_t progress(states[t]) + bias[view] + noise * N(0, 1)

``null=True`` replaces the progress term by a draw from U(0, 1) per segment, independent of the states (a
null VLM that knows nothing, on the oracle's [0, 1] scale, with the same bias and noise): a method that
gains from it has found task information somewhere other than the VLM.

Its embeddings put that score on a circle: ``[s, sqrt(1 - s^2), 0, ...]`` with ``s = clip(score, -1, 1)``
against the text embedding ``[1, 0, ...]``, so the cosine with the prompt is ``s`` and the cosine of two
segments is ``cos(arccos s_i - arccos s_j)`` (close scores, similar segments). It lets every reward
method run end to end where no VLM weights exist, and lets tests check what a method learns from a
known signal, including a known view bias.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from vlm.backbones.base import VideoTextBackbone

LABEL = "synthetic (test instrument, not a VLM)"


class SyntheticBackbone(VideoTextBackbone):
    """Scores from states: progress + per-view bias + seeded noise; see the module docstring."""

    name = "synthetic"
    is_synthetic = True
    needs_frames = False
    frames_per_clip = 0
    """It consumes no frames: nothing needs rendering for it."""
    image_size = 0

    def __init__(self, progress: Callable[[np.ndarray], np.ndarray], *, view_bias: Mapping[str, float] | None = None,
                 default_bias: float = 0.0, noise: float = 0.0, scale: float = 1.0, offset: float = 0.0, seed: int = 0,
                 embed_dim: int = 2, view_embedding: float = 0.0,
                 views: Sequence[str] = ("az000", "az090", "az180", "az270"), null: bool = False) -> None:
        super().__init__()
        if embed_dim < 2:
            raise ValueError("the synthetic backbone needs embed_dim >= 2")
        if noise < 0:
            raise ValueError(f"noise must be >= 0, got {noise}")
        self.progress = progress
        self.view_bias = dict(view_bias or {})
        self.default_bias, self.noise = float(default_bias), float(noise)
        self.scale, self.offset = float(scale), float(offset)
        if view_embedding < 0:
            raise ValueError(f"view_embedding must be >= 0, got {view_embedding}")
        self.view_embedding, self.views = float(view_embedding), tuple(views)
        if self.view_embedding and embed_dim < 2 + len(self.views):
            embed_dim = 2 + len(self.views)
        self.seed, self.embed_dim, self.null = seed, embed_dim, bool(null)
        self.rng = np.random.default_rng(seed)
        what = "U(0,1) [null: no task knowledge]" if self.null else "progress"
        self.description = (f"{LABEL}: score = {self.offset:g} + {self.scale:g}*{what} + bias[view] "
                            f"+ {self.noise:g}*N(0,1); bias {self.view_bias or {}} (others {self.default_bias:g})")

    @property
    def display_name(self) -> str:
        return LABEL

    def bias(self, view: str) -> float:
        """The configured bias of a view (``default_bias`` for views not listed)."""
        return float(self.view_bias.get(view, self.default_bias))

    def mean_progress(self, states: np.ndarray) -> np.ndarray:
        """[B] mean over each segment's T steps of the task's progress of states[B, T, obs_dim]."""
        states = np.asarray(states, dtype=np.float64)
        if states.ndim != 3:
            raise ValueError(f"expected states[B, T, obs_dim], got shape {states.shape}")
        if self.null:  # independent of the states, from the backbone's own (checkpointed) generator
            return self.rng.uniform(0.0, 1.0, states.shape[0])
        p = np.asarray(self.progress(states), dtype=np.float64)
        if p.shape != states.shape[:2]:
            raise ValueError(f"progress function returned shape {p.shape}, expected {states.shape[:2]}")
        return p.mean(axis=1)

    def encode_states(self, states: np.ndarray, views: str | Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
        """(embeddings float32[B, D], scores float32[B]) of segments' states seen from ``views`` (one or B)."""
        prog = self.mean_progress(states)
        b = prog.shape[0]
        views = [views] * b if isinstance(views, str) else list(views)
        if len(views) != b:
            raise ValueError(f"{len(views)} views for {b} segments")
        bias = np.array([self.bias(v) for v in views], dtype=np.float64)
        content = self.offset + self.scale * prog + self.noise * self.rng.standard_normal(b)
        score = content + bias
        if not self.view_embedding:
            return self.score_embedding(score), score.astype(np.float32)
        return self.content_view_embedding(content, views), score.astype(np.float32)

    def content_view_embedding(self, content: np.ndarray, views: Sequence[str]) -> np.ndarray:
        """Like a real VLM's: the unbiased content on the first two axes plus ``view_embedding`` times a
        one-hot of the view (same-view clips look alike), normalised. The score keeps the view bias."""
        emb = self.score_embedding(content).astype(np.float64)
        for k, v in enumerate(views):
            if v in self.views:
                emb[k, 2 + self.views.index(v)] = self.view_embedding
        return (emb / np.linalg.norm(emb, axis=1, keepdims=True)).astype(np.float32)

    def score_embedding(self, score: np.ndarray) -> np.ndarray:
        """Unit vectors whose cosine with the text embedding is clip(score, -1, 1)."""
        s = np.clip(np.asarray(score, dtype=np.float64), -1.0, 1.0)
        emb = np.zeros((s.shape[0], self.embed_dim), dtype=np.float32)
        emb[:, 0], emb[:, 1] = s, np.sqrt(1.0 - s**2)
        return emb

    def encode_text(self, texts: Sequence[str]) -> np.ndarray:
        """The same unit vector [1, 0, ...] for every prompt (the score does not depend on the text)."""
        out = np.zeros((len(texts), self.embed_dim), dtype=np.float32)
        out[:, 0] = 1.0
        return out

    def encode_video(self, frames: np.ndarray) -> np.ndarray:
        raise TypeError(f"{LABEL} reads states, not frames: call encode_states(states, views)")

    def state_dict(self) -> dict[str, Any]:
        """The noise generator's state: a checkpoint keeps it, so a resumed run draws the noise it would have."""
        return {"rng": self.rng.bit_generator.state}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.rng.bit_generator.state = state["rng"]

    def info(self) -> dict:
        return {**super().info(), "label": LABEL, "view_bias": self.view_bias, "default_bias": self.default_bias,
                "noise": self.noise, "scale": self.scale, "offset": self.offset, "seed": self.seed,
                "view_embedding": self.view_embedding, "null": self.null}


def make_synthetic(*, device: str = "cpu", batch_size: int = 32, weights: str | None = None, task: object = None,
                   progress: Callable[[np.ndarray], np.ndarray] | None = None, **options: object) -> SyntheticBackbone:
    """Build the synthetic instrument; ``progress`` defaults to ``task.progress``. Options as `SyntheticBackbone`."""
    if weights is not None:
        raise ValueError(f"{LABEL} has no weights (got weights={weights!r})")
    progress = progress or getattr(task, "progress", None)
    if progress is None:
        raise ValueError(f"{LABEL} needs a progress function: pass task=<TaskSpec with .progress> "
                         "or progress=<callable>")
    return SyntheticBackbone(progress, **options)  # type: ignore[arg-type]
