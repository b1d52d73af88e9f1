"""What ``harness probe`` measures of a score against the ground truth besides `core.stats`'s correlations and
AUROC: the order of pairs and the spread over views. Non-finite entries are ignored pairwise; nan where undefined.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from core.stats import finite_pairs


def pair_agreement(scores: Sequence[float] | np.ndarray, truth: Sequence[float] | np.ndarray,
                   min_gap: float = 0.0) -> float:
    """Of the pairs whose ``truth`` differs by more than ``min_gap``, the fraction the score orders the same way
    (a tied score counts 1/2); nan without such a pair."""
    s, t = finite_pairs(scores, truth)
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
