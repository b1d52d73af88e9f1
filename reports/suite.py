"""What a suite's report holds: the per-task results table, the variants table, the normalised aggregates
(IQM, mean, optimality gap with bootstrap intervals) and the ablation normalised by the base method.

A run's score is its last evaluation (``eval.csv``; the summary's ``final`` when there is none) or, with
``at_step``, its last evaluation at or before that step, on the catalog's metric (each task's own, or the one
``--metric`` chose). Cells with fewer seeds than asked, or with no-op runs, are marked (`reports.marks`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from core.stats import Interval, Ties, aggregate_intervals, mean_std
from reports.catalog import Catalog
from reports.grouping import column_title, order_labels, scored_runs
from reports.load import RunRecord, task_score
from reports.marks import column_flags, mark_table, merge, pooled_note
from reports.normalisation import DESCRIPTIONS
from reports.references import place_references
from reports.tables import Cell, Column, ResultTable, SimpleTable, finalize

ABLATION_BASE = "mvr"
"""The method whose variants the paper's ablation figure divides by its own mean (the figure is MVR's)."""
GAP_THRESHOLD = {"max-return": "max_return", "random-success": "the success bar"}
"""What a normalised score of 1 (the optimality gap's threshold) is under each normalisation."""
UNNORMALISABLE = {"max-return": "their runs' meta.json records no max_return",
                  "random-success": "no success bar or no measured random-policy return"}
"""Why a return cannot be normalised under each normalisation."""
METRIC_TITLES = {"return": "episode return", "success": "success rate"}
"""How tables, headings and axes name the metric they show."""


@dataclass
class SuiteReport:
    """Everything computed for one suite: its tables, aggregates and ablation (the figures are drawn from them)."""

    suite: str
    table: ResultTable
    with_references: ResultTable | None = None
    variants: ResultTable | None = None
    aggregates: dict[str, dict[str, Interval]] = field(default_factory=dict)
    aggregate_table: SimpleTable | None = None
    ablation: dict[str, dict[str, tuple[float, float | None]]] = field(default_factory=dict)
    ablation_table: SimpleTable | None = None
    aggregate_note: str = ""
    """Why there are no aggregates (no task's score could be normalised), '' otherwise."""


def results_table(
    suite: str,
    cells: dict[tuple[str, str], list[RunRecord]],
    labels: Sequence[str],
    catalog: Catalog,
    at_step: int | None = None,
    ddof: int = 0,
    ties: Ties = "min",
    name: str | None = None,
    min_seeds: int | None = None,
) -> ResultTable:
    """Per-task mean ± std over seeds of each column's scores, with bars, bold, average ranks and the marks of
    cells with fewer seeds than ``min_seeds`` (else than the table's fullest cell) or with no-op runs."""
    tasks = catalog.order_tasks(suite, {t for t, lab in cells if lab in labels})
    infos = {t: catalog.info(suite, t) for t in tasks}
    metrics = {i["metric"] for i in infos.values()}
    if len(metrics) > 1:
        raise ValueError(f"suite {suite} mixes task metrics {sorted(metrics)}; one table needs one metric")
    metric = metrics.pop() if metrics else "return"
    columns, table_cells, behind = [], {}, {}
    for lab in labels:
        group_all = [r for (t, lb), g in cells.items() if lb == lab for r in g]
        if not group_all:
            continue
        method, _, variant = lab.partition("/")
        columns.append(Column(key=lab, title=column_title(group_all), method=method, variant=variant or None))
        for t in tasks:
            scored = scored_runs(cells.get((t, lab), []), at_step)
            if not scored:
                continue
            values = [task_score(s, infos[t]) for _, s, _ in scored]
            mean, std = mean_std(values, ddof)
            steps = [st for _, _, st in scored if st is not None]
            table_cells[(t, lab)] = Cell(mean=mean, std=std, n=len(values), seeds=tuple(r.seed for r, _, _ in scored),
                                         step=max(steps) if steps else None)
            behind[(t, lab)] = [r for r, _, _ in scored]
    what = f"final {METRIC_TITLES[metric]}"
    step_note = f"at step {at_step}" if at_step is not None else "at the last evaluation"
    notes = [f"Mean ± std (ddof={ddof}) over seeds of each run's {what} {step_note}.",
             "Bold: best printed mean per task among our columns (ties all bold; none when the best is 0)."]
    if metric == "return" and any(infos[t]["success_bar"] is not None for t in tasks):
        notes.append("✓ (LaTeX \\cmark): the mean return reaches the task's success bar.")
    notes.append(f"Average rank: mean over tasks of the rank of each column's mean ({ties} rank for ties; "
                 "tasks a column lacks are left out of its mean).")
    table = ResultTable(
        name=name or suite, suite=suite, metric=metric, tasks=tasks, columns=columns, cells=table_cells,
        success_bars={t: infos[t]["success_bar"] for t in tasks},
        max_returns={t: infos[t]["max_return"] for t in tasks},
        groups=catalog.groups(suite, tasks), titles=catalog.titles(suite, tasks), notes=notes, ties=ties,
    )
    return mark_table(finalize(table), behind, min_seeds)


def normalised_per_task(
    cells: dict[tuple[str, str], list[RunRecord]], lab: str, tasks: Sequence[str], suite: str,
    catalog: Catalog, at_step: int | None,
) -> tuple[list[np.ndarray], list[str]]:
    """Column ``lab``'s normalised scores, one array of seeds per task that has any, and those tasks."""
    per_task, used = [], []
    for t in tasks:
        info = catalog.info(suite, t)
        scored = scored_runs(cells.get((t, lab), []), at_step)
        vals = [catalog.normalise(task_score(s, info), suite, t) for _, s, _ in scored]
        vals = [v for v in vals if not np.isnan(v)]
        if vals:
            per_task.append(np.asarray(vals))
            used.append(t)
    return per_task, used


def _fmt_iv(iv: Interval) -> str:
    return f"{iv.point:.3f} [{iv.low:.3f}, {iv.high:.3f}]"


def build_suite(
    suite: str,
    cells: dict[tuple[str, str], list[RunRecord]],
    catalog: Catalog,
    *,
    at_step: int | None = None,
    with_references: str | None = None,
    ddof: int = 0,
    ties: Ties = "min",
    reps: int = 2000,
    seed: int = 0,
    min_seeds: int | None = None,
) -> SuiteReport:
    """Main table, variants table, aggregates (IQM, mean, optimality gap) and MVR-normalised ablation of a suite."""
    labels = order_labels((lab for _, lab in cells), catalog)
    main = [lab for lab in labels if "/" not in lab]
    variants = [lab for lab in labels if "/" in lab]
    table = results_table(suite, cells, main or labels, catalog, at_step, ddof, ties, name=f"{suite}_results",
                          min_seeds=min_seeds)
    rep = SuiteReport(suite=suite, table=table)
    if with_references:
        rep.with_references = place_references(table, with_references)
        rep.with_references.name = f"{suite}_with_references"
        rep.with_references.notes.append("Reference columns are not bold and not ranked; ranks are among ours.")
    if variants and main:
        bases = [lab for lab in main if any(v.startswith(lab + "/") for v in variants)]
        rep.variants = results_table(suite, cells, bases + variants, catalog, at_step, ddof, ties,
                                     name=f"{suite}_variants", min_seeds=min_seeds)
    # aggregates over normalised scores
    all_tasks = table.tasks
    rows = []
    for lab in main or labels:
        per_task, used = normalised_per_task(cells, lab, all_tasks, suite, catalog, at_step)
        if not per_task:
            continue
        ivs = aggregate_intervals(per_task, reps=reps, seed=seed)
        title = next(c.title for c in table.columns if c.key == lab)
        rep.aggregates[title] = ivs
        marks = column_flags(table, lab)
        rows.append([f"{title} {marks}" if marks else title, str(sum(len(a) for a in per_task)),
                     f"{len(used)}/{len(all_tasks)}", _fmt_iv(ivs["iqm"]), _fmt_iv(ivs["mean"]),
                     _fmt_iv(ivs["optimality_gap"])])
    norm = DESCRIPTIONS[catalog.normalisation] if table.metric == "return" else "success rate"
    if not rows and table.cells:
        rep.aggregate_note = (f"No aggregates: no {suite} task's {METRIC_TITLES[table.metric]} can be normalised "
                              f"as {norm} ({UNNORMALISABLE[catalog.normalisation]}).")
    if rows:
        rep.aggregate_table = SimpleTable(
            name=f"{suite}_aggregates",
            header=["Method", "Runs", "Tasks", "IQM [95% CI]", "Mean [95% CI]", "Optimality gap [95% CI]"],
            rows=rows,
            notes=[f"Normalised score: {norm}. IQM pools all runs (25% trimmed each side); mean and optimality "
                   f"gap (gamma = 1: {GAP_THRESHOLD[catalog.normalisation] if table.metric == 'return' else 'success'}"
                   f") average per-task means; 95% percentile intervals from a stratified bootstrap "
                   f"({reps} resamples of runs within each task, seed {seed})."],
            caption=f"{suite}: aggregate normalised scores ({norm})",
            mark_notes=list(filter(None, [pooled_note(merge(*(column_flags(table, lab) for lab in main or labels)),
                                                      "the per-task results")])),
        )
    # ablation normalised by the base method (the paper's ablation figure: MVR)
    base_title = catalog.method_title(ABLATION_BASE)
    abl = [v for v in variants if v.startswith(ABLATION_BASE + "/")]
    if abl and ABLATION_BASE in main:
        base_cells = {t: table.cells.get((t, ABLATION_BASE)) for t in all_tasks}
        vt = rep.variants
        flags: dict[tuple[str, str], str] = {}
        for t in catalog.order_tasks(suite, {t for (t, lab) in cells if lab in abl}):
            base = base_cells.get(t)
            if base is None or base.mean == 0 or vt is None:
                continue
            row = {}
            for v in abl:
                c = vt.cells.get((t, v))
                if c is not None:
                    row[v.partition("/")[2]] = (c.mean / base.mean, None if c.std is None else c.std / abs(base.mean))
                    flags[(t, v.partition("/")[2])] = merge(c.flags, vt.cells[(t, ABLATION_BASE)].flags
                                                            if (t, ABLATION_BASE) in vt.cells else base.flags)
            if row:
                rep.ablation[t] = row
        if rep.ablation:
            names = sorted({v for r in rep.ablation.values() for v in r})
            arows = [[catalog.title(suite, t)] + [" ".join(filter(None, (_fmt_ratio(rep.ablation[t].get(v)),
                                                                         flags.get((t, v)))))
                                                  for v in names] for t in rep.ablation]
            means = [np.mean([rep.ablation[t][v][0] for t in rep.ablation if v in rep.ablation[t]]) for v in names]
            arows.append(["Mean over tasks"] + [f"{m:.2f}" for m in means])
            rep.ablation_table = SimpleTable(
                name=f"{suite}_ablation", header=["Task"] + names, rows=arows,
                notes=[f"Each variant's mean score divided by {base_title}'s mean on the same task (1.00 = as good "
                       f"as {base_title}); ± is the variant's std divided by {base_title}'s mean."],
                caption=f"{suite}: ablations normalised by {base_title}",
                mark_notes=list(filter(None, [pooled_note(merge(*flags.values()), "the variants table")])),
            )
    return rep


def _fmt_ratio(x: tuple[float, float | None] | None) -> str:
    if x is None:
        return "—"
    return f"{x[0]:.2f}" if x[1] is None else f"{x[0]:.2f} ± {x[1]:.2f}"
