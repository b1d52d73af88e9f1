"""A suite's figures and the data each is drawn from: learning curves per task, the performance profile of the
normalised scores, the aggregate intervals and the ablation normalised by the base method.

Legends mark methods as the tables do (`reports.marks`): a curve drawn from fewer seeds than asked (``min_seeds``,
else the most seeds any curve of the figure has) or from no-op runs, listed in a footnote; the profile and
aggregate figures mark a method whose table cells are marked.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from core.stats import performance_profile_ci
from reports.catalog import Catalog
from reports.load import RunRecord, curve
from reports.marks import column_flags, entry, expected_seeds, flags, legend, merge, pooled_note
from reports.plots import plot_ablation, plot_aggregates, plot_learning_curves, plot_performance_profiles
from reports.suite import ABLATION_BASE, METRIC_TITLES, SuiteReport, normalised_per_task


def curve_legend(
    rep: SuiteReport, cells: dict[tuple[str, str], list[RunRecord]], catalog: Catalog, min_seeds: int | None,
) -> tuple[dict[tuple[str, str], list[RunRecord]], dict[str, str], list[str]]:
    """The curves' runs per (task, column) (runs with evaluations), each column's legend label (its title and the
    marks of any of its curves) and the footnote lines naming the marked curves."""
    table = rep.table
    titles = {col.key: col.title for col in table.columns}
    drawn = {}
    for t in table.tasks:
        for key in titles:
            group = [r for r in cells.get((t, key), []) if r.evals]
            if group:
                drawn[(t, key)] = group
    entries = {(t, k): entry(f"{catalog.title(rep.suite, t)} / {titles[k]}", g) for (t, k), g in drawn.items()}
    expected = expected_seeds((e.seeds for e in entries.values()), min_seeds)
    labels = {}
    for key, title in titles.items():
        marks = merge(*(flags(e, expected) for (_, k), e in entries.items() if k == key))
        labels[key] = f"{title} {marks}" if marks else title
    return drawn, labels, legend(list(entries.values()), expected, min_seeds)


def suite_plots(
    rep: SuiteReport, cells: dict[tuple[str, str], list[RunRecord]], catalog: Catalog,
    out_dir: Path, formats: Sequence[str], at_step: int | None, reps: int, seed: int,
    min_seeds: int | None = None,
) -> list[Path]:
    """Write a suite's figures into ``out_dir``: learning curves, performance profile, aggregates and (with
    variants of the base method) the normalised ablation; returns the files written."""
    suite, table = rep.suite, rep.table
    paths: list[Path] = []
    drawn, labels, footnotes = curve_legend(rep, cells, catalog, min_seeds)
    curves: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]] = {}
    for (t, key), group in drawn.items():
        curves.setdefault(catalog.title(suite, t), {})[labels[key]] = curve(group, catalog.info(suite, t))
    ylabel = METRIC_TITLES[table.metric]
    bars = {catalog.title(suite, t): b for t, b in table.success_bars.items()}
    paths += plot_learning_curves(curves, out_dir / f"{suite}_curves", formats, ylabel, bars,
                                  suptitle=f"{suite}: evaluation {ylabel} (mean ± std over seeds)",
                                  footnotes=footnotes)
    cols = {col.title: " ".join(filter(None, (col.title, column_flags(table, col.key)))) for col in table.columns}
    pooled = [pooled_note(merge(*(column_flags(table, c.key) for c in table.columns)), "the per-task results")]
    xlabel = f"normalised {ylabel}" if table.metric == "return" else ylabel
    profiles = {}
    for col in table.columns:
        per_task, _ = normalised_per_task(cells, col.key, table.tasks, suite, catalog, at_step)
        if per_task:
            hi_tau = max(1.0, max(float(a.max()) for a in per_task))
            taus = np.linspace(0.0, hi_tau, 101)
            p, lo, hi = performance_profile_ci(per_task, taus, reps=reps, seed=seed)
            profiles[cols[col.title]] = (taus, p, lo, hi)
    paths += plot_performance_profiles(profiles, out_dir / f"{suite}_profile", formats,
                                       title=f"{suite}: performance profile", xlabel=xlabel,
                                       footnotes=list(filter(None, pooled)))
    paths += plot_aggregates({cols.get(k, k): v for k, v in rep.aggregates.items()}, out_dir / f"{suite}_aggregates",
                             formats, title=f"{suite}: aggregates (95% stratified-bootstrap CIs)", xlabel=xlabel,
                             footnotes=list(filter(None, pooled)))
    if rep.ablation:
        ablation = {catalog.title(suite, t): row for t, row in rep.ablation.items()}
        paths += plot_ablation(ablation, out_dir / f"{suite}_ablation", formats,
                               title=f"{suite}: ablations normalised by {catalog.method_title(ABLATION_BASE)}")
    return paths
