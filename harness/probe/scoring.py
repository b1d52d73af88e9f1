"""Scoring probe episodes through a method's own reward path, and measuring each signal against the ground truth.

A method films a probe episode as it films a training episode: its declared `Filming` (backbone, segment
length, stride, frame alignment) builds one `runtime.video.VideoScorer`, which renders only the frames the
backbone reads, from the episode's recorded physics states in its own scene, and encodes each view's clips in
batches. What the method reads from the scored segments is `RewardMethod.score_segments` (ψ; VLM-RM's
goal-baseline reward; RoboCLIP's one whole-episode similarity). With a trained run (``--checkpoint``) the
method's learned signals are measured too: its per-state signals (MVR: f) and r_VLM(s_t), from the state alone.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from core.stats import auroc, pearson, spearman
from harness.probe.metrics import pair_agreement, view_spread
from harness.probe.sets import ProbeEpisode, ProbeSet
from methods.base import Episode, RewardMethod, Segment
from runtime.video import VideoScorer

ALL_VIEWS = "all views"
"""The view label of a filmed signal averaged over the probed views."""
STATES = "states"
"""The view label of learned signals, which read states, not frames (f, r_VLM)."""


@dataclass
class Signal:
    """One signal of one view on every episode of a probe set: the episode scores and the per-step series."""

    name: str
    """``ψ`` (what the method reads from scored segments), or a learned one (``f``, ``r_VLM``)."""
    view: str
    episode_scores: np.ndarray
    """float64[N]: the episode's score (the mean of its step scores where defined; nan: never scored)."""
    step_scores: list[np.ndarray]
    """Per episode float64[T]: the score each step carries (a segment's score on every step it spans; nan where
    no scored segment covers the step)."""


def step_series(segments: Sequence[Segment], scores: np.ndarray, length: int, steps: int) -> np.ndarray:
    """float64[steps]: each step's mean score over the segments covering it (``length`` 0: the whole episode)."""
    total, count = np.zeros(steps), np.zeros(steps)
    span = length or steps
    for seg, s in zip(segments, scores, strict=True):
        total[seg.start : seg.start + span] += s
        count[seg.start : seg.start + span] += 1
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, total / np.maximum(count, 1), np.nan)


def episode_record(ep: ProbeEpisode, index: int) -> Episode:
    """A probe episode as the method and the scorer receive training episodes."""
    return Episode(index=index, env_rank=0, observations=ep.observations, task_rewards=ep.task_rewards,
                   successes=ep.successes, physics=ep.physics, scene=ep.scene, end_step=0)


def film(probe: ProbeSet, method: RewardMethod, scorer: VideoScorer, views: Sequence[str],
         log: Callable[[str], Any] | None = None, keep: list[list[Segment]] | None = None) -> list[Signal]:
    """ψ of every probe episode from each of ``views``, one `Signal` per view plus their mean (``all views``);
    ``keep`` (a list) receives each episode's scored segments."""
    assert method.filming is not None
    length = method.filming.segment_length
    per_view: dict[str, list[np.ndarray]] = {v: [] for v in views}
    for i, ep in enumerate(probe.episodes):
        segments = scorer.score_episode(episode_record(ep, i), list(views))
        if keep is not None:
            keep.append(segments)
        for v in views:
            mine = [s for s in segments if s.view == v]
            scores = method.score_segments(mine) if mine else np.zeros(0)
            per_view[v].append(step_series(mine, np.asarray(scores, np.float64), length, ep.length))
        if log is not None and (i + 1) % 5 == 0:
            log(f"[probe] {probe.task}: {i + 1}/{len(probe.episodes)} episodes filmed")
    out = [Signal("ψ", v, np.array([_mean(s) for s in steps]), steps) for v, steps in per_view.items()]
    if len(views) > 1:
        stacked = [_nanmean_rows(np.stack([per_view[v][i] for v in views])) for i in range(len(probe.episodes))]
        out.append(Signal("ψ", ALL_VIEWS, np.array([_mean(s) for s in stacked]), stacked))
    return out


def _nanmean_rows(x: np.ndarray) -> np.ndarray:
    """Column means over the finite entries of x[V, T] (nan where a column has none)."""
    ok = np.isfinite(x)
    total = np.where(ok, x, 0.0).sum(axis=0)
    n = ok.sum(axis=0)
    return np.where(n > 0, total / np.maximum(n, 1), np.nan)


def _mean(x: np.ndarray) -> float:
    x = np.asarray(x, np.float64)
    return float(np.nanmean(x)) if np.isfinite(x).any() else math.nan


def learned(probe: ProbeSet, method: RewardMethod, r_vlm: Callable[[np.ndarray], np.ndarray]) -> list[Signal]:
    """A trained method's per-state signals (`RewardMethod.state_signals`) and r_VLM of every probe step."""
    series: dict[str, list[np.ndarray]] = {}
    for ep in probe.episodes:
        for s in method.state_signals(ep.observations):
            series.setdefault(s.symbol, []).append(np.asarray(s.values, np.float64))
        series.setdefault("r_VLM", []).append(np.asarray(r_vlm(ep.observations), np.float64))
    return [Signal(name, STATES, np.array([_mean(s) for s in steps]), steps) for name, steps in series.items()]


@dataclass
class SignalRow:
    """The probe's numbers of one signal and view on one task (a row of its tables)."""

    task: str
    signal: str
    view: str
    episodes: int
    successes: int
    spearman_progress: float
    """Spearman over episodes of (episode score, mean oracle progress)."""
    spearman_return: float
    """Spearman over episodes of (episode score, dense task return)."""
    auroc: float
    """AUROC of the episode score, success (final step) against failure."""
    pairs: float
    """Fraction of episode pairs (progress differing by more than `PAIR_GAP`) the score orders like progress."""
    step_corr: float
    """Pearson over every scored step of every episode of (step score, the oracle's progress of that step)."""
    mean_score: float
    """Mean episode score (its spread over views is the view bias)."""
    view_spread: float = math.nan
    """On the ``all views`` row: max - min over views of the mean score (the view bias MVR exists to remove)."""
    by_behaviour: dict[str, float] = field(default_factory=dict)
    """Mean episode score of each behaviour of the set (expert, stopped-0.50, random, ...)."""


PAIR_GAP = 0.02
"""Episode pairs whose mean progress differs by at most this are not counted in `SignalRow.pairs` (ties)."""


def measure(probe: ProbeSet, signal: Signal) -> SignalRow:
    """The numbers of one signal against the set's ground truth."""
    eps = probe.episodes
    x = signal.episode_scores
    progress = np.array([e.mean_progress for e in eps])
    returns = np.array([e.task_return for e in eps])
    success = np.array([e.success for e in eps], np.float64)
    steps_x = np.concatenate(signal.step_scores) if eps else np.zeros(0)
    steps_p = np.concatenate([e.progress for e in eps]).astype(np.float64) if eps else np.zeros(0)
    kinds = dict.fromkeys(e.behaviour for e in eps)
    by = {k: _mean(np.array([s for s, e in zip(x, eps, strict=True) if e.behaviour == k])) for k in kinds}
    return SignalRow(probe.task, signal.name, signal.view, len(eps), int(success.sum()), spearman(x, progress),
                     spearman(x, returns), auroc(x, success), pair_agreement(x, progress, PAIR_GAP),
                     pearson(steps_x, steps_p), _mean(x), by_behaviour=by)


def measure_all(probe: ProbeSet, signals: Sequence[Signal]) -> list[SignalRow]:
    """Rows of every signal; the ``all views`` row of each filmed signal carries the spread of its views' means."""
    rows = [measure(probe, s) for s in signals]
    for row in rows:
        if row.view == ALL_VIEWS:
            views = {r.view: r.mean_score for r in rows if r.signal == row.signal and r.view != ALL_VIEWS}
            row.view_spread = view_spread(views)
    return rows
