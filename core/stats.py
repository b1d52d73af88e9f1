"""The project's one statistics module: correlations and AUROC (probe, analyze, MVR's diagnostics, benchmarks) and
the report's per-task ranks, IQM / mean / optimality gap with stratified-bootstrap intervals and profiles.

Correlations take plain sequences, ignore non-finite entries pairwise, and return nan where the quantity is undefined
(fewer than 3 pairs, a constant series, one class empty), so a table cell says "undefined" rather than a made-up
number.

Aggregates follow rliable (Agarwal et al., 2021, "Deep RL at the Edge of the Statistical Precipice"):
scores are normalised per task, one array of run scores per task ("per_task"), the IQM is the 25 %
trimmed mean of all run scores pooled, the mean is the mean of per-task means, the optimality gap is
``gamma - mean(min(score, gamma))``, and 95 % intervals come from a stratified bootstrap (runs resampled
with replacement within each task) with the percentile method.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

Ties = Literal["min", "average", "dense"]
Scores = Sequence[Sequence[float]] | Sequence[np.ndarray] | np.ndarray
"""Run scores per task: a list of per-task arrays (tasks may differ in run count) or rliable's [runs, tasks]."""
Taus = Sequence[float] | np.ndarray
TIES = ("min", "average", "dense")


def rank_rows(values: np.ndarray, higher_is_better: bool = True, ties: Ties = "min") -> np.ndarray:
    """Rank the columns within each row (1 = best); NaN cells stay NaN and are not counted.

    ``ties="min"`` gives tied entries the best rank they share (1, 1, 3: the paper's Table 2),
    ``"average"`` the mean of the ranks they span (1.5, 1.5, 3), ``"dense"`` consecutive ranks (1, 1, 2).
    """
    if ties not in TIES:
        raise ValueError(f"unknown ties rule {ties!r}; valid: {', '.join(TIES)}")
    v = np.atleast_2d(np.asarray(values, dtype=float))
    v = v if higher_is_better else -v
    ranks = np.full(v.shape, np.nan)
    for i, row in enumerate(v):
        ok = ~np.isnan(row)
        present = row[ok]
        better = (present[None, :] > present[:, None]).sum(axis=1)
        if ties == "min":
            r = 1.0 + better
        elif ties == "average":
            equal = (present[None, :] == present[:, None]).sum(axis=1)
            r = 1.0 + better + (equal - 1) / 2.0
        else:
            r = np.array([1.0 + len(np.unique(present[present > x])) for x in present])
        ranks[i, ok] = r
    return ranks


def average_ranks(values: np.ndarray, higher_is_better: bool = True, ties: Ties = "min") -> np.ndarray:
    """Mean over rows (tasks) of each column's rank; a column's missing tasks are left out of its mean."""
    ranks = rank_rows(values, higher_is_better, ties)
    with np.errstate(invalid="ignore"):
        counts = (~np.isnan(ranks)).sum(axis=0)
        sums = np.nansum(ranks, axis=0)
    return np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)


def mean_std(values: Sequence[float], ddof: int = 0) -> tuple[float, float | None]:
    """Mean and standard deviation (``ddof=0``, as the paper's own columns); std None with too few values."""
    x = np.asarray(values, dtype=float)
    if x.size == 0:
        raise ValueError("mean_std of no values")
    std = float(np.std(x, ddof=ddof)) if x.size > ddof else None
    return float(np.mean(x)), std


def _as_per_task(per_task: Scores) -> list[np.ndarray]:
    """Per-task score arrays; a 2-D array is read rliable-style as ``scores[runs, tasks]``."""
    if isinstance(per_task, np.ndarray) and per_task.ndim == 2:
        arrays = [per_task[:, j].astype(float) for j in range(per_task.shape[1])]
    else:
        arrays = [np.asarray(x, dtype=float).ravel() for x in per_task]
    if not arrays or any(a.size == 0 for a in arrays):
        raise ValueError("aggregate metrics need at least one task and one run score per task")
    if any(np.isnan(a).any() for a in arrays):
        raise ValueError("aggregate metrics got NaN scores (a task without max_return cannot be normalised)")
    return arrays


# Batched statistics: each takes per-task arrays of shape [batch, n_task] and returns [batch].

def _iqm_batched(samples: list[np.ndarray]) -> np.ndarray:
    pooled = np.sort(np.concatenate(samples, axis=1), axis=1)
    n = pooled.shape[1]
    cut = int(0.25 * n)  # same cut as scipy.stats.trim_mean(x, 0.25)
    return pooled[:, cut:n - cut].mean(axis=1)


def _mean_batched(samples: list[np.ndarray]) -> np.ndarray:
    return np.mean([s.mean(axis=1) for s in samples], axis=0)


def _median_batched(samples: list[np.ndarray]) -> np.ndarray:
    return np.median(np.stack([s.mean(axis=1) for s in samples], axis=1), axis=1)


def _optimality_gap_batched(samples: list[np.ndarray], gamma: float = 1.0) -> np.ndarray:
    return gamma - np.mean([np.minimum(s, gamma).mean(axis=1) for s in samples], axis=0)


AGGREGATES: dict[str, Callable[[list[np.ndarray]], np.ndarray]] = {
    "iqm": _iqm_batched,
    "mean": _mean_batched,
    "median": _median_batched,
    "optimality_gap": _optimality_gap_batched,
}
"""Aggregate metrics by name; the optimality gap uses gamma = 1 (the normalised maximum)."""


def _point(name: str, per_task: Scores) -> float:
    arrays = _as_per_task(per_task)
    return float(AGGREGATES[name]([a[None, :] for a in arrays])[0])


def iqm(per_task: Scores) -> float:
    """Interquartile mean: mean of the middle 50 % of all run scores pooled over tasks (25 % cut each side)."""
    return _point("iqm", per_task)


def aggregate_mean(per_task: Scores) -> float:
    """Mean over tasks of the per-task mean score (each task weighs the same)."""
    return _point("mean", per_task)


def optimality_gap(per_task: Scores, gamma: float = 1.0) -> float:
    """How far scores fall short of ``gamma``: ``gamma - mean(min(score, gamma))`` with per-task means."""
    arrays = _as_per_task(per_task)
    return float(_optimality_gap_batched([a[None, :] for a in arrays], gamma)[0])


@dataclass(frozen=True)
class Interval:
    """A point estimate with its bootstrap confidence interval."""

    point: float
    low: float
    high: float


def bootstrap_samples(
    per_task: Scores, reps: int = 2000, seed: int = 0
) -> list[np.ndarray]:
    """Stratified bootstrap resamples: for each task, ``reps`` draws of its runs with replacement ([reps, n_t])."""
    if reps < 1:
        raise ValueError(f"reps must be >= 1, got {reps}")
    arrays = _as_per_task(per_task)
    rng = np.random.default_rng(seed)
    return [a[rng.integers(0, a.size, size=(reps, a.size))] for a in arrays]


def _percentile_interval(stats: np.ndarray, ci: float) -> tuple[float, float]:
    if not 0.0 < ci < 1.0:
        raise ValueError(f"confidence level must be in (0, 1), got {ci}")
    lo, hi = np.percentile(stats, [50.0 * (1.0 - ci), 50.0 * (1.0 + ci)])
    return float(lo), float(hi)


def aggregate_intervals(
    per_task: Scores,
    metrics: Sequence[str] = ("iqm", "mean", "optimality_gap"),
    reps: int = 2000,
    ci: float = 0.95,
    seed: int = 0,
) -> dict[str, Interval]:
    """Point estimates and stratified-bootstrap percentile intervals of the named aggregates (same resamples)."""
    unknown = [m for m in metrics if m not in AGGREGATES]
    if unknown:
        raise ValueError(f"unknown aggregate metric(s) {', '.join(unknown)}; valid: {', '.join(AGGREGATES)}")
    arrays = _as_per_task(per_task)
    samples = bootstrap_samples(arrays, reps, seed)
    out = {}
    for name in metrics:
        fn = AGGREGATES[name]
        point = float(fn([a[None, :] for a in arrays])[0])
        lo, hi = _percentile_interval(fn(samples), ci)
        out[name] = Interval(point, lo, hi)
    return out


def stratified_bootstrap_ci(
    per_task: Scores,
    metric: str = "iqm",
    reps: int = 2000,
    ci: float = 0.95,
    seed: int = 0,
) -> Interval:
    """One aggregate with its stratified-bootstrap interval; the same seed gives the same interval."""
    return aggregate_intervals(per_task, (metric,), reps, ci, seed)[metric]


ProfileKind = Literal["runs", "tasks"]


def _profile_batched(samples: list[np.ndarray], taus: np.ndarray, kind: ProfileKind) -> np.ndarray:
    """[batch, len(taus)] fraction of runs (averaged over tasks) or of task means with score > tau."""
    if kind == "runs":
        return np.mean([(s[:, :, None] > taus).mean(axis=1) for s in samples], axis=0)
    if kind == "tasks":
        means = np.stack([s.mean(axis=1) for s in samples], axis=1)
        return (means[:, :, None] > taus).mean(axis=1)
    raise ValueError(f"unknown profile kind {kind!r}; valid: runs, tasks")


def performance_profile(
    per_task: Scores, taus: Taus, kind: ProfileKind = "runs"
) -> np.ndarray:
    """Score distribution: for each tau the fraction of runs scoring above it (``kind="tasks"``: of task means).

    ``"runs"`` averages each task's fraction of runs > tau over tasks (rliable's run-score distribution
    when every task has the same number of runs); ``"tasks"`` is the average-score distribution.
    """
    arrays = _as_per_task(per_task)
    return _profile_batched([a[None, :] for a in arrays], np.asarray(taus, dtype=float), kind)[0]


def performance_profile_ci(
    per_task: Scores,
    taus: Taus,
    kind: ProfileKind = "runs",
    reps: int = 2000,
    ci: float = 0.95,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Performance profile with pointwise stratified-bootstrap intervals: (profile, low, high)."""
    arrays = _as_per_task(per_task)
    taus_arr = np.asarray(taus, dtype=float)
    point = _profile_batched([a[None, :] for a in arrays], taus_arr, kind)[0]
    boot = _profile_batched(bootstrap_samples(arrays, reps, seed), taus_arr, kind)
    lo = np.percentile(boot, 50.0 * (1.0 - ci), axis=0)
    hi = np.percentile(boot, 50.0 * (1.0 + ci), axis=0)
    return point, lo, hi


# --- correlations ---------------------------------------------------------------------------------------------
def finite_pairs(x: Sequence[float] | np.ndarray, y: Sequence[float] | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The pairs of ``x`` and ``y`` (same shape) where both are finite, as float64 arrays."""
    a, b = np.asarray(x, np.float64), np.asarray(y, np.float64)
    if a.shape != b.shape:
        raise ValueError(f"paired series differ in shape: {a.shape} and {b.shape}")
    keep = np.isfinite(a) & np.isfinite(b)
    return a[keep], b[keep]


def ranks(x: Sequence[float] | np.ndarray) -> np.ndarray:
    """Ranks 1..n with ties given their average rank (Spearman's convention)."""
    x = np.asarray(x, np.float64)
    order = np.argsort(x, kind="mergesort")
    r = np.empty(len(x), np.float64)
    r[order] = np.arange(1, len(x) + 1)
    _, inverse, counts = np.unique(x, return_inverse=True, return_counts=True)
    sums = np.bincount(inverse, weights=r)
    return np.asarray((sums / counts)[inverse], np.float64)


def pearson(x: Sequence[float] | np.ndarray, y: Sequence[float] | np.ndarray) -> float:
    """Pearson's r over the finite pairs (nan: fewer than 3 pairs or a constant series)."""
    a, b = finite_pairs(x, y)
    if len(a) < 3 or a.std() == 0 or b.std() == 0:
        return math.nan
    return float(np.corrcoef(a, b)[0, 1])


def spearman(x: Sequence[float] | np.ndarray, y: Sequence[float] | np.ndarray) -> float:
    """Spearman's rank correlation (Pearson's r of average ranks) over the finite pairs."""
    a, b = finite_pairs(x, y)
    if len(a) < 3:
        return math.nan
    return pearson(ranks(a), ranks(b))


def auroc(scores: Sequence[float] | np.ndarray, labels: Sequence[bool | float] | np.ndarray) -> float:
    """P(score of a positive > score of a negative), ties counted 1/2 (Mann-Whitney U / (n+ n-)); nan when
    either class is empty."""
    s, y = finite_pairs(scores, np.asarray(labels, np.float64))
    pos, neg = s[y > 0], s[y <= 0]
    if not len(pos) or not len(neg):
        return math.nan
    r = ranks(np.concatenate([pos, neg]))
    u = r[: len(pos)].sum() - len(pos) * (len(pos) + 1) / 2
    return float(u / (len(pos) * len(neg)))


def difference_interval(a: Sequence[float], b: Sequence[float], reps: int = 2000, ci: float = 0.95,
                        seed: int = 0) -> Interval:
    """mean(a) - mean(b) with a bootstrap percentile interval, each sample resampled within itself (two strata):
    an arm against its control over seeds, e.g. MVR-Sparse's success minus TQC-Sparse's."""
    x, y = np.asarray(a, np.float64), np.asarray(b, np.float64)
    x, y = x[np.isfinite(x)], y[np.isfinite(y)]
    if not len(x) or not len(y):
        return Interval(math.nan, math.nan, math.nan)
    sx, sy = bootstrap_samples([x, y], reps, seed)
    lo, hi = _percentile_interval(sx.mean(axis=1) - sy.mean(axis=1), ci)
    return Interval(float(x.mean() - y.mean()), lo, hi)
