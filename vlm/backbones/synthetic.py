"""The synthetic backbone: a test instrument, NOT a vision-language model.

It never looks at frames. Its score of a segment is computed from the segment's *states* with a
task-supplied ground-truth progress function (``TaskSpec.progress``), plus a configurable bias per view
and Gaussian noise from its own seeded generator:

    score = offset + scale * mean_t progress(states[t]) + bias[view] + noise * N(0, 1)

Its default units are a real video-text model's (`VLM_OFFSET`, `VLM_SPAN`): a cosine of 0.20 for no progress and
0.24 for full progress, so scores differ by a few hundredths, as ViCLIP's and CLIP's do; bias and noise are in the
same units. ``scale=1, offset=0, clip_angle=0`` is the earlier instrument (scores 0..1 plus the bias).

``null=True`` replaces the progress term by a draw from U(0, 1) per segment, independent of the states (a
null VLM that knows nothing, on the oracle's [0, 1] scale, with the same bias and noise): a method that
gains from it has found task information somewhere other than the VLM.

Its embeddings are unit vectors whose cosine with the text embedding ``[1, 0, ...]`` is the score
``s = clip(score, -1, 1)``: ``[s, sqrt(1 - s^2) cos(a), sqrt(1 - s^2) sin(a), 0, ...]``, where the angle
``a = clip_angle * (content - offset) / scale`` (degrees) turns with the unbiased content (progress plus noise)
orthogonally to the text. So two clips' cosine follows their content, as a real VLM's clip-to-clip similarity
does (0.04 .. 1 between no and full progress at the default 90 degrees), while each clip's text cosine keeps
a real model's narrow range. ``clip_angle=0`` gives ``[s, sqrt(1 - s^2), 0, ...]``: clip cosines
``cos(arccos s_i - arccos s_j)`` follow the scores alone (the earlier instrument's embedding, which at a
cosine's range would make every pair of clips look alike). It lets every reward
method run end to end where no VLM weights exist, and lets tests check what a method learns from a
known signal, including a known view bias.

A run sets these options in its ``synthetic.*`` config section (`vlm.backbones.synthetic_options`), which the
backbone's registration turns into this factory's keyword options.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from vlm.backbones.base import VideoTextBackbone
from vlm.backbones.synthetic_options import CLIP_ANGLE, VLM_OFFSET, VLM_SPAN

LABEL = "synthetic (test instrument, not a VLM)"


class SyntheticBackbone(VideoTextBackbone):
    """Scores from states: progress + per-view bias + seeded noise; see the module docstring."""

    name = "synthetic"
    scores_states = True
    needs_frames = False
    frames_per_clip = 0
    """It consumes no frames: nothing needs rendering for it."""
    image_size = 0

    def __init__(self, progress: Callable[[np.ndarray], np.ndarray], *, view_bias: Mapping[str, float] | None = None,
                 default_bias: float = 0.0, noise: float = 0.0, scale: float = VLM_SPAN, offset: float = VLM_OFFSET,
                 clip_angle: float = CLIP_ANGLE, seed: int = 0, embed_dim: int = 3, view_embedding: float = 0.0,
                 views: Sequence[str] = ("az000", "az090", "az180", "az270"), null: bool = False) -> None:
        super().__init__()
        if embed_dim < 2 or (clip_angle and embed_dim < 3):
            raise ValueError(f"the synthetic backbone needs embed_dim >= {3 if clip_angle else 2} "
                             f"(got {embed_dim}; clip_angle {clip_angle:g})")
        if not scale > 0:
            raise ValueError(f"scale must be > 0, got {scale}")
        if noise < 0:
            raise ValueError(f"noise must be >= 0, got {noise}")
        self.progress = progress
        self.view_bias = dict(view_bias or {})
        self.default_bias, self.noise = float(default_bias), float(noise)
        self.scale, self.offset, self.clip_angle = float(scale), float(offset), float(clip_angle)
        if view_embedding < 0:
            raise ValueError(f"view_embedding must be >= 0, got {view_embedding}")
        self.view_embedding, self.views = float(view_embedding), tuple(views)
        self.first_view_axis = 3 if self.clip_angle else 2
        if self.view_embedding and embed_dim < self.first_view_axis + len(self.views):
            embed_dim = self.first_view_axis + len(self.views)
        self.seed: int | list[int]
        self.seed, self.embed_dim, self.null = seed, embed_dim, bool(null)
        self.rng = np.random.default_rng(seed)
        what = "U(0,1) [null: no task knowledge]" if self.null else "progress"
        self.description = (f"{LABEL}: score = {self.offset:g} + {self.scale:g}*{what} + bias[view] "
                            f"+ {self.noise:g}*N(0,1); bias {self.view_bias or {}} (others {self.default_bias:g}); "
                            f"clip angle {self.clip_angle:g} deg")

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
            return self.rng.uniform(0.0, 1.0, int(states.shape[0]))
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
            return self.score_embedding(score, content), score.astype(np.float32)
        return self.content_view_embedding(content, views), score.astype(np.float32)

    def content_view_embedding(self, content: np.ndarray, views: Sequence[str]) -> np.ndarray:
        """Like a real VLM's: the unbiased content on the first axes plus ``view_embedding`` times a
        one-hot of the view (same-view clips look alike), normalised. The score keeps the view bias."""
        emb = self.score_embedding(content, content).astype(np.float64)
        for k, v in enumerate(views):
            if v in self.views:
                emb[k, self.first_view_axis + self.views.index(v)] = self.view_embedding
        return (emb / np.linalg.norm(emb, axis=1, keepdims=True)).astype(np.float32)

    def score_embedding(self, score: np.ndarray, content: np.ndarray | None = None) -> np.ndarray:
        """Unit vectors whose cosine with the text embedding is clip(score, -1, 1), turned by the content's angle
        orthogonally to the text (see the module docstring; ``content`` None: the score's own)."""
        s = np.clip(np.asarray(score, dtype=np.float64), -1.0, 1.0)
        emb = np.zeros((s.shape[0], self.embed_dim), dtype=np.float32)
        rest = np.sqrt(1.0 - s**2)
        emb[:, 0] = s
        if not self.clip_angle:
            emb[:, 1] = rest
            return emb
        c = np.asarray(score if content is None else content, dtype=np.float64)
        angle = np.deg2rad(self.clip_angle * (c - self.offset) / self.scale)
        emb[:, 1], emb[:, 2] = rest * np.cos(angle), rest * np.sin(angle)
        return emb

    def encode_text(self, texts: Sequence[str]) -> np.ndarray:
        """The same unit vector [1, 0, ...] for every prompt (the score does not depend on the text)."""
        out = np.zeros((len(texts), self.embed_dim), dtype=np.float32)
        out[:, 0] = 1.0
        return out

    def encode_video(self, frames: np.ndarray) -> np.ndarray:
        raise TypeError(f"{LABEL} reads states, not frames: call encode_states(states, views)")

    def reseed(self, seed: int | Sequence[int]) -> None:
        """Restart the generator (noise and null draws) from ``seed``: the probe gives each task its own stream."""
        self.seed = seed if isinstance(seed, int) else [int(s) for s in seed]
        self.rng = np.random.default_rng(seed)

    def state_dict(self) -> dict[str, Any]:
        """The noise generator's state: a checkpoint keeps it, so a resumed run draws the noise it would have."""
        return {"rng": self.rng.bit_generator.state}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.rng.bit_generator.state = state["rng"]

    def info(self) -> dict:
        return {**super().info(), "label": LABEL, "view_bias": self.view_bias, "default_bias": self.default_bias,
                "noise": self.noise, "scale": self.scale, "offset": self.offset, "clip_angle": self.clip_angle,
                "seed": self.seed,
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
