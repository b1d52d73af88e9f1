"""What ``harness probe`` measures of a score against the ground truth: rank correlation, AUROC, pair order.

Every function takes plain sequences, ignores non-finite entries pairwise, and returns nan where the quantity is
undefined (fewer than 3 pairs, a constant series, one class empty), so a table cell says "undefined" rather than
a made-up number.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from methods.common import pearson


def _finite_pairs(x: Sequence[float], y: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    a, b = np.asarray(x, np.float64), np.asarray(y, np.float64)
    if a.shape != b.shape:
        raise ValueError(f"paired series differ in shape: {a.shape} and {b.shape}")
    keep = np.isfinite(a) & np.isfinite(b)
    return a[keep], b[keep]


def ranks(x: np.ndarray) -> np.ndarray:
    """Ranks 1..n with ties given their average rank (Spearman's convention)."""
    x = np.asarray(x, np.float64)
    order = np.argsort(x, kind="mergesort")
    r = np.empty(len(x), np.float64)
    r[order] = np.arange(1, len(x) + 1)
    _, inverse, counts = np.unique(x, return_inverse=True, return_counts=True)
    sums = np.bincount(inverse, weights=r)
    return (sums / counts)[inverse]


def pearson_r(x: Sequence[float], y: Sequence[float]) -> float:
    """Pearson's r over the finite pairs (nan: fewer than 3 pairs or a constant series)."""
    a, b = _finite_pairs(x, y)
    return pearson(list(a), list(b))


def spearman(x: Sequence[float], y: Sequence[float]) -> float:
    """Spearman's rank correlation (Pearson's r of average ranks) over the finite pairs."""
    a, b = _finite_pairs(x, y)
    if len(a) < 3:
        return math.nan
    return pearson_r(ranks(a), ranks(b))


def auroc(scores: Sequence[float], labels: Sequence[bool | float]) -> float:
    """P(score of a positive > score of a negative), ties counted 1/2 (Mann-Whitney U / (n+ n-)); nan when
    either class is empty."""
    s, y = _finite_pairs(scores, np.asarray(labels, np.float64))
    pos, neg = s[y > 0], s[y <= 0]
    if not len(pos) or not len(neg):
        return math.nan
    r = ranks(np.concatenate([pos, neg]))
    u = r[: len(pos)].sum() - len(pos) * (len(pos) + 1) / 2
    return float(u / (len(pos) * len(neg)))


def pair_agreement(scores: Sequence[float], truth: Sequence[float], min_gap: float = 0.0) -> float:
    """Of the pairs whose ``truth`` differs by more than ``min_gap``, the fraction the score orders the same way
    (a tied score counts 1/2); nan without such a pair."""
    s, t = _finite_pairs(scores, truth)
    i, j = np.triu_indices(len(s), k=1)
    dt, ds = t[i] - t[j], s[i] - s[j]
    keep = np.abs(dt) > min_gap
    if not keep.any():
        return math.nan
    agree = np.where(ds[keep] == 0, 0.5, (np.sign(ds[keep]) == np.sign(dt[keep])).astype(np.float64))
    return float(agree.mean())


def view_spread(per_view: dict[str, float]) -> float:
    """Max minus min over views of a per-view quantity (nan with fewer than two finite views)."""
    v = [x for x in per_view.values() if math.isfinite(x)]
    return float(max(v) - min(v)) if len(v) >= 2 else math.nan
