"""core.stats: correlations, ranks with ties, IQM / mean / optimality gap, bootstrap intervals, profiles."""

from __future__ import annotations

import math

import numpy as np
import pytest

from core.stats import (
    aggregate_intervals,
    aggregate_mean,
    average_ranks,
    iqm,
    mean_std,
    optimality_gap,
    performance_profile,
    performance_profile_ci,
    rank_rows,
    stratified_bootstrap_ci,
)
from reports.load import TaskInfo, normalised

ROW = [0.2, 0.2, 0.4, 0.1, 0.0]


@pytest.mark.parametrize(
    ("ties", "expected"),
    [("min", [2, 2, 1, 4, 5]), ("average", [2.5, 2.5, 1, 4, 5]), ("dense", [2, 2, 1, 3, 4])],
)
def test_rank_rows_ties(ties: str, expected: list[float]) -> None:
    assert rank_rows(np.array([ROW]), ties=ties)[0].tolist() == expected


def test_rank_rows_lower_is_better_and_missing() -> None:
    ranks = rank_rows(np.array([[3.0, np.nan, 1.0, 3.0]]), higher_is_better=False)[0]
    assert ranks[0] == 2 and ranks[2] == 1 and ranks[3] == 2 and math.isnan(ranks[1])


def test_average_ranks_by_hand() -> None:
    # task 1: a > b > c; task 2: b = c > a (min ties: b 1, c 1, a 3); task 3: c missing, a > b
    values = np.array([[3.0, 2.0, 1.0], [0.0, 5.0, 5.0], [9.0, 8.0, np.nan]])
    assert average_ranks(values).tolist() == pytest.approx([(1 + 3 + 1) / 3, (2 + 1 + 2) / 3, (3 + 1) / 2])
    assert average_ranks(values, ties="average").tolist() == pytest.approx(
        [(1 + 3 + 1) / 3, (2 + 1.5 + 2) / 3, (3 + 1.5) / 2])


def test_rank_rows_rejects_unknown_ties() -> None:
    with pytest.raises(ValueError, match="unknown ties rule 'max'; valid: min, average, dense"):
        rank_rows(np.array([[1.0]]), ties="max")  # type: ignore[arg-type]


def test_normalisation() -> None:
    ret = TaskInfo(metric="return", max_return=1000.0, success_bar=700.0)
    assert normalised(735.03, ret) == pytest.approx(0.73503)
    assert normalised(0.6, TaskInfo(metric="success", max_return=None, success_bar=None)) == 0.6
    assert math.isnan(normalised(10.0, TaskInfo(metric="return", max_return=None, success_bar=None)))


def test_mean_std_population_by_default() -> None:
    # the paper's 0.20 ± 0.24 and 0.20 ± 0.40 over five seeds are population stds (ddof=0)
    assert mean_std([0, 0, 0, 0.5, 0.5]) == pytest.approx((0.2, math.sqrt(0.06)))
    assert mean_std([0, 0, 0, 0, 1]) == pytest.approx((0.2, 0.4))
    # TD-MPC2's DreamerV3 hammer seeds [0, 0, .3] give the paper's 0.10 ± 0.17 only with ddof=1
    assert mean_std([0, 0, 0.3], ddof=1)[1] == pytest.approx(0.1732, abs=1e-4)
    assert mean_std([5.0], ddof=1) == (5.0, None)


def test_iqm_by_hand() -> None:
    assert iqm([[1, 5, 3, 7], [2, 8, 4, 6]]) == pytest.approx(4.5)  # pooled 1..8 -> mean(3, 4, 5, 6)
    assert iqm([[0, 0, 0, 1, 2, 3, 10, 50, 100, 1000]]) == pytest.approx(66 / 6)  # cut 2 each side
    assert iqm([[0.2, 0.4], [1.0]]) == pytest.approx(1.6 / 3)  # 3 scores: int(0.75) = 0 cut
    # rliable layout: scores[runs, tasks]
    assert iqm(np.array([[1.0, 2.0], [5.0, 8.0], [3.0, 4.0], [7.0, 6.0]])) == pytest.approx(4.5)


def test_mean_and_optimality_gap_by_hand() -> None:
    assert aggregate_mean([[0.2, 0.4], [1.0]]) == pytest.approx(0.65)  # per-task means 0.3 and 1.0
    # min(x, 1): [0.5, 1.0] -> 0.75 and [0.25] -> 0.25; gap = 1 - 0.5
    assert optimality_gap([[0.5, 1.5], [0.25]]) == pytest.approx(0.5)
    assert optimality_gap([[0.5, 1.5], [0.25]], gamma=0.5) == pytest.approx(0.5 - (0.5 + 0.25) / 2)


def test_aggregates_reject_nan_and_empty() -> None:
    with pytest.raises(ValueError, match="NaN"):
        iqm([[0.1, math.nan]])
    with pytest.raises(ValueError, match="at least one task"):
        iqm([[]])


def test_bootstrap_is_reproducible_under_a_seed() -> None:
    per_task = [[0.1, 0.5, 0.9, 0.3, 0.7], [0.2, 0.25, 0.8], [0.0, 1.0, 0.6, 0.4]]
    a = stratified_bootstrap_ci(per_task, "iqm", reps=500, seed=7)
    b = stratified_bootstrap_ci(per_task, "iqm", reps=500, seed=7)
    c = stratified_bootstrap_ci(per_task, "iqm", reps=500, seed=8)
    assert a == b
    assert (a.low, a.high) != (c.low, c.high)
    assert a.point == pytest.approx(iqm(per_task))
    assert a.low <= a.point <= a.high
    both = aggregate_intervals(per_task, reps=500, seed=7)
    assert both["iqm"] == a
    assert both["mean"].point == pytest.approx(aggregate_mean(per_task))
    assert both["optimality_gap"].point == pytest.approx(1 - aggregate_mean(per_task))


def test_bootstrap_interval_by_hand() -> None:
    # one task, runs {0, 1}: the resampled mean is 0 (p=1/4), 0.5 (1/2) or 1 (1/4) -> 95 % interval [0, 1]
    iv = stratified_bootstrap_ci([[0.0, 1.0]], "mean", reps=4000, seed=0)
    assert (iv.point, iv.low, iv.high) == (0.5, 0.0, 1.0)
    # constant scores: the interval collapses onto the point
    flat = stratified_bootstrap_ci([[0.3, 0.3, 0.3], [0.7, 0.7]], "iqm", reps=200, seed=1)
    assert flat.low == pytest.approx(flat.point) and flat.high == pytest.approx(flat.point)


def test_bootstrap_is_stratified() -> None:
    # every resample keeps each task's run count, so a task with one run always contributes its value
    iv = stratified_bootstrap_ci([[0.0, 1.0], [0.5]], "mean", reps=2000, seed=0)
    assert (iv.low, iv.high) == (0.25, 0.75)


def test_performance_profile_by_hand() -> None:
    per_task = [[0.2, 0.6], [0.9, 0.1]]
    assert performance_profile(per_task, [0.0, 0.5, 0.95]).tolist() == [1.0, 0.5, 0.0]
    # task means 0.4 and 0.5: strictly above 0.5 none
    assert performance_profile(per_task, [0.0, 0.45, 0.5], kind="tasks").tolist() == [1.0, 0.5, 0.0]
    p, lo, hi = performance_profile_ci(per_task, [0.0, 0.5], reps=300, seed=3)
    assert p.tolist() == [1.0, 0.5]
    assert lo[0] == hi[0] == 1.0 and lo[1] <= 0.5 <= hi[1]


def test_each_statistic_has_one_implementation():
    """Reports, the probe, analyze, MVR's diagnostics and the benchmarks share `core.stats`: no module defines its
    own correlation, AUROC, IQM or t-interval, nor calls numpy's or scipy's correlations itself."""
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    own = re.compile(r"^\s*def (pearson\w*|spearman\w*|auroc|ranks|iqm|mean_ci|t_interval)\b|corrcoef|spearmanr|"
                     r"scipy\.stats|T95\b", re.M)
    found = []
    for folder in ("core", "tasks", "experiments", "vlm", "methods", "runtime", "harness", "reports", "benchmarks"):
        for path in sorted((root / folder).rglob("*.py")):
            if path == root / "core" / "stats.py":
                continue
            found += [f"{path.relative_to(root)}: {m.group(0).strip()}" for m in own.finditer(path.read_text())]
    assert not found, found


def test_correlations_ignore_non_finite_pairs_and_say_undefined():
    import math

    from core.stats import auroc, pearson, ranks, spearman

    assert pearson([1, 2, 3, float("nan")], [2, 4, 7, 1]) == pytest.approx(np.corrcoef([1, 2, 3], [2, 4, 7])[0, 1])
    assert math.isnan(pearson([1, 2], [3, 4])) and math.isnan(pearson([1, 1, 1], [1, 2, 3]))
    assert list(ranks([3.0, 1.0, 3.0, 2.0])) == [3.5, 1.0, 3.5, 2.0]
    assert spearman([1, 2, 3, 4], [10, 20, 30, 1000]) == pytest.approx(1.0)
    assert auroc([0.9, 0.8, 0.1, 0.8], [1, 1, 0, 0]) == pytest.approx((1 + 1 + 1 + 0.5) / 4)
    assert math.isnan(auroc([0.1, 0.2], [0, 0]))


def test_difference_interval_covers_the_difference_and_is_seeded():
    from core.stats import difference_interval

    a, b = [0.2, 0.3, 0.25, 0.35, 0.3], [0.0, 0.05, 0.0, 0.1, 0.05]
    d = difference_interval(a, b)
    assert d.point == pytest.approx(0.28 - 0.04) and d.low < d.point < d.high and d.low > 0
    assert difference_interval(a, b) == d  # the same seed, the same interval
    same = difference_interval([0.1, 0.1, 0.1], [0.1, 0.1])
    assert (same.point, same.low, same.high) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    assert math.isnan(difference_interval([], b).point)
