"""Cutting episodes into fixed-length segments and choosing (and rendering) only the frames a backbone reads.

Conventions (tested exactly):
- An episode of ``n_steps`` recorded states (index t = 0..n_steps-1) holds the segments
  ``[start, start + length)`` for ``start = 0, stride, 2*stride, ...`` with ``start + length <= n_steps``;
  a partial tail is dropped (`segment_starts`).
- Frame sampling is uniform: the segment is cut into ``n_frames`` bins ``[lo_i, hi_i)``,
  ``lo_i = start + floor(i * length / n_frames)``, and each frame is one step of its bin (``align``,
  `methods.base.FRAME_ALIGNS`): ``start`` its first step ``lo_i`` (MVR's code; start + 0, 8, ..., 56 for a
  64-step segment and 8 frames), ``middle`` ``(lo_i + hi_i - 1) // 2`` (InternVideo's evaluation
  ``get_frame_indices(..., 'middle')``; start + 3, 11, ..., 59) or ``center``
  ``start + floor((2*i + 1) * length / (2 * n_frames))`` (start + 4, 12, ..., 60).
- Rendering replays recorded physics states in a `SceneRenderer` (its own model copy in the episode's scene, its
  own MjData): each needed step is
  set and drawn once, even when overlapping segments (stride < length) share it, and no other step is.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from core.rendering import SceneRenderer
from methods.base import FRAME_ALIGNS

Align = Literal["start", "middle", "center"]
DEFAULT_LENGTH = 64
"""T_video of the MVR paper."""


def segment_starts(n_steps: int, length: int = DEFAULT_LENGTH, stride: int = DEFAULT_LENGTH) -> list[int]:
    """Start steps of the full segments of an ``n_steps`` episode: 0, stride, ... while start + length <= n_steps."""
    if length < 1 or stride < 1:
        raise ValueError(f"length and stride must be >= 1, got length={length}, stride={stride}")
    return list(range(0, n_steps - length + 1, stride)) if n_steps >= length else []


def frame_indices(start: int, length: int = DEFAULT_LENGTH, n_frames: int = 8, align: Align = "start") -> np.ndarray:
    """int64[n_frames] steps sampled uniformly from ``[start, start + length)`` (see the module docstring)."""
    if n_frames < 0 or n_frames > length:
        raise ValueError(f"cannot sample {n_frames} distinct frames from a {length}-step segment")
    i = np.arange(n_frames, dtype=np.int64)
    lo = (i * length) // n_frames
    if align == "start":
        return start + lo
    if align == "middle":
        return start + (lo + ((i + 1) * length) // n_frames - 1) // 2
    if align == "center":
        return start + ((2 * i + 1) * length) // (2 * n_frames)
    raise ValueError(f"align must be one of {', '.join(FRAME_ALIGNS)}, got {align!r}")


def segment_frame_indices(n_steps: int, length: int = DEFAULT_LENGTH, stride: int = DEFAULT_LENGTH,
                          n_frames: int = 8, align: Align = "start") -> tuple[np.ndarray, np.ndarray]:
    """(starts int64[S], frame steps int64[S, n_frames]) of every full segment of an episode."""
    starts = np.asarray(segment_starts(n_steps, length, stride), dtype=np.int64)
    idx = np.stack([frame_indices(int(s), length, n_frames, align) for s in starts]) if len(starts) else (
        np.zeros((0, n_frames), np.int64))
    return starts, idx


def segment_states(states: np.ndarray, length: int = DEFAULT_LENGTH, stride: int = DEFAULT_LENGTH) -> np.ndarray:
    """float[S, length, dim]: the states of every full segment (what a state-scoring backbone and MVR's f read)."""
    states = np.asarray(states)
    starts = segment_starts(len(states), length, stride)
    if not starts:
        return np.zeros((0, length, *states.shape[1:]), dtype=states.dtype)
    return np.stack([states[s : s + length] for s in starts])


@dataclass(frozen=True)
class SegmentFrames:
    """The rendered frames of an episode's segments from one view."""

    view: str
    starts: np.ndarray
    """int64[S] first step of each segment."""
    indices: np.ndarray
    """int64[S, n_frames] the step each frame shows."""
    frames: np.ndarray
    """uint8[S, n_frames, H, W, 3], ready for ``backbone.encode_video``."""

    @property
    def rendered_steps(self) -> np.ndarray:
        """The distinct steps that were rendered, sorted."""
        return np.unique(self.indices)


def render_segments(renderer: SceneRenderer, physics_states: np.ndarray, views: str | Sequence[str], *,
                    scene: Mapping[str, np.ndarray] | None, length: int = DEFAULT_LENGTH,
                    stride: int = DEFAULT_LENGTH, n_frames: int = 8, align: Align = "start",
                    ) -> dict[str, SegmentFrames]:
    """Render only the sampled frames of every full segment, from one view or several (the all-view ablation).

    ``physics_states``: float[T, state_dim] from `capture_state`, one per step, and ``scene`` the episode's
    (`capture_scene` after its reset; None only where the task's resets write nothing into the model). Each
    needed step's state is loaded once and drawn from every requested view. Returns view -> `SegmentFrames`.
    """
    views = [views] if isinstance(views, str) else list(views)
    renderer.set_scene(scene)
    starts, idx = segment_frame_indices(len(physics_states), length, stride, n_frames, align)
    drawn: dict[str, dict[int, np.ndarray]] = {v: {} for v in views}
    for step in np.unique(idx):
        renderer.set_state(physics_states[int(step)])
        for v in views:
            drawn[v][int(step)] = renderer.render(v)
    out = {}
    for v in views:
        first = next(iter(drawn[v].values()), None)
        h, w = first.shape[:2] if first is not None else (0, 0)
        frames = np.zeros((len(starts), n_frames, h, w, 3), dtype=np.uint8)
        for s in range(len(starts)):
            for j in range(n_frames):
                frames[s, j] = drawn[v][int(idx[s, j])]
        out[v] = SegmentFrames(v, starts, idx, frames)
    return out


def render_segment_frames(renderer: SceneRenderer, physics_states: np.ndarray, view: str,
                          **kwargs: object) -> SegmentFrames:
    """`render_segments` for a single view."""
    return render_segments(renderer, physics_states, view, **kwargs)[view]  # type: ignore[arg-type]
