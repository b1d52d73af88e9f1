"""A suite's figures and the data each is drawn from: learning curves per task, the performance profile of the
normalised scores, the aggregate intervals and the ablation normalised by the base method.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from reports.catalog import Catalog
from reports.load import RunRecord, curve
from reports.plots import plot_ablation, plot_aggregates, plot_learning_curves, plot_performance_profiles
from reports.stats import performance_profile_ci
from reports.suite import ABLATION_BASE, SuiteReport, normalised_per_task


def suite_plots(
    rep: SuiteReport, cells: dict[tuple[str, str], list[RunRecord]], catalog: Catalog,
    out_dir: Path, formats: Sequence[str], at_step: int | None, reps: int, seed: int,
) -> list[Path]:
    """Write a suite's figures into ``out_dir``: learning curves, performance profile, aggregates and (with
    variants of the base method) the normalised ablation; returns the files written."""
    suite, table = rep.suite, rep.table
    paths: list[Path] = []
    curves = {}
    for t in table.tasks:
        info = catalog.info(suite, t)
        series = {}
        for col in table.columns:
            group = [r for r in cells.get((t, col.key), []) if r.evals]
            if group:
                series[col.title] = curve(group, info)
        if series:
            curves[catalog.title(suite, t)] = series
    ylabel = "return" if table.metric == "return" else "success rate"
    bars = {catalog.title(suite, t): b for t, b in table.success_bars.items()}
    paths += plot_learning_curves(curves, out_dir / f"{suite}_curves", formats, ylabel, bars,
                                  suptitle=f"{suite}: evaluation {ylabel} (mean ± std over seeds)")
    profiles = {}
    for col in table.columns:
        per_task, _ = normalised_per_task(cells, col.key, table.tasks, suite, catalog, at_step)
        if per_task:
            hi_tau = max(1.0, max(float(a.max()) for a in per_task))
            taus = np.linspace(0.0, hi_tau, 101)
            p, lo, hi = performance_profile_ci(per_task, taus, reps=reps, seed=seed)
            profiles[col.title] = (taus, p, lo, hi)
    paths += plot_performance_profiles(profiles, out_dir / f"{suite}_profile", formats,
                                       title=f"{suite}: performance profile")
    paths += plot_aggregates(rep.aggregates, out_dir / f"{suite}_aggregates", formats,
                             title=f"{suite}: aggregates (95% stratified-bootstrap CIs)")
    if rep.ablation:
        ablation = {catalog.title(suite, t): row for t, row in rep.ablation.items()}
        paths += plot_ablation(ablation, out_dir / f"{suite}_ablation", formats,
                               title=f"{suite}: ablations normalised by {catalog.method_title(ABLATION_BASE)}")
    return paths
