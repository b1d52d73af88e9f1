"""Build a whole report from a runs directory: tables, aggregates, plots, references and the run checks.

``build_report`` is the single entry point behind ``harness report``; ``check_runs`` is the gate behind
``harness report --check``. A run's score is its last evaluation (``eval.csv``; the summary's ``final``
when there is none) or, with ``at_step``, its last evaluation at or before that step.
"""

from __future__ import annotations

import csv
import io
from collections import defaultdict
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from reports.catalog import Catalog
from reports.load import (
    LONG_TABLE_COLUMNS,
    RunRecord,
    Score,
    curve,
    load_runs,
    long_table,
    metric_value,
    run_score,
)
from reports.normalisation import DESCRIPTIONS, check_normalisation
from reports.plots import plot_ablation, plot_aggregates, plot_learning_curves, plot_performance_profiles
from reports.references import load_reference, place_references, resolve_reference_names
from reports.stats import Interval, Ties, aggregate_intervals, mean_std, performance_profile_ci
from reports.tables import Cell, Column, ResultTable, SimpleTable, finalize, render

FORMATS = ("md", "latex", "csv", "png", "pdf")
"""Output formats: ``md`` report.md, ``latex`` .tex tables, ``csv`` tables and long tables, ``png``/``pdf`` plots."""
_FORMAT_ALIASES = {"markdown": "md", "tex": "latex"}

DEFAULT_AGENT = "TQC"
"""The agent a method's title implies. Another agent is appended (``MVR-SAC``); a method whose registered title
is this agent alone (task-only: ``TQC``) takes the run's agent as its title (``SAC``)."""
ABLATION_BASE = "mvr"
"""The method whose variants the paper's ablation figure divides by its own mean (the figure is MVR's)."""


class ReportCheckError(ValueError):
    """``check`` found problems (too few seeds, mixed env versions or budgets, unfinished runs)."""

    def __init__(self, problems: Sequence[str]) -> None:
        self.problems = list(problems)
        super().__init__(f"report check failed with {len(self.problems)} problem(s):\n"
                         + "\n".join(f"  - {p}" for p in self.problems))


@dataclass
class SuiteReport:
    """Everything computed for one suite: tables, aggregates and their plots."""

    suite: str
    table: ResultTable
    with_references: ResultTable | None = None
    variants: ResultTable | None = None
    aggregates: dict[str, dict[str, Interval]] = field(default_factory=dict)
    aggregate_table: SimpleTable | None = None
    ablation: dict[str, dict[str, tuple[float, float | None]]] = field(default_factory=dict)
    ablation_table: SimpleTable | None = None


@dataclass
class ReportResult:
    """What ``build_report`` produced: the Markdown text, the files written and the computed tables."""

    markdown: str
    paths: list[Path]
    suites: dict[str, SuiteReport]
    problems: list[str]
    runs: int


# ---------------------------------------------------------------- grouping

def _label_key(label: str, catalog: Catalog) -> tuple[int, str, str]:
    method, _, variant = label.partition("/")
    return catalog.method_order(method), method, variant


def order_labels(labels: Iterable[str], catalog: Catalog) -> list[str]:
    """Columns in the methods' registration order (recorded in meta.json), variants after their base."""
    return sorted(set(labels), key=lambda lab: _label_key(lab, catalog))


def column_title(runs: Sequence[RunRecord]) -> str:
    """Column title of a group of runs: the method's registered title ('MVR'; 'TQC' for task-only), the agent
    when it is not TQC ('MVR-SAC'; task-only on SAC: 'SAC'), then '(variant)'."""
    title, variant = runs[0].method_title, runs[0].variant
    agents = {r.agent for r in runs if r.agent}
    agent = agents.pop().upper() if len(agents) == 1 else None
    if agent and agent != DEFAULT_AGENT:
        title = agent if title == DEFAULT_AGENT else f"{title}-{agent}"
    return f"{title} ({variant})" if variant else title


def group_runs(runs: Iterable[RunRecord]) -> dict[str, dict[tuple[str, str], list[RunRecord]]]:
    """``suite -> (task, label) -> runs`` (sorted by seed)."""
    out: dict[str, dict[tuple[str, str], list[RunRecord]]] = defaultdict(lambda: defaultdict(list))
    for r in runs:
        out[r.suite][(r.task, r.label)].append(r)
    for cells in out.values():
        for group in cells.values():
            group.sort(key=lambda r: r.seed)
    return {s: dict(c) for s, c in out.items()}


def _scores(runs: Sequence[RunRecord], at_step: int | None) -> list[tuple[RunRecord, Score, int | None]]:
    out = []
    for r in runs:
        s = run_score(r, at_step)
        if s is not None:
            out.append((r, s, s.step))
    return out


# ---------------------------------------------------------------- checks

def _fmt_values(groups: dict[object, list[str]]) -> str:
    return "; ".join(f"{v!r} ({', '.join(who)})" for v, who in groups.items())


_CELL_ATTRS: dict[str, Callable[[RunRecord], object]] = {
    "env version": lambda r: r.env_version or "(unknown: no meta.json env_version)",
    "budget": lambda r: f"{r.budget}, {'?' if r.steps is None else r.steps} steps",
    "agent": lambda r: r.agent,
    "backbone": lambda r: r.backbone,
}
"""What every run of one cell must share."""


def check_runs(
    runs: Path | str | Sequence[RunRecord],
    *,
    min_seeds: int | None = None,
    at_step: int | None = None,
    suites: Sequence[str] | None = None,
    tasks: Sequence[str] | None = None,
    methods: Sequence[str] | None = None,
    require_complete: bool = True,
    raise_on_problems: bool = False,
) -> list[str]:
    """Problems that make a table cell untrustworthy, as clear one-line messages (empty list: all good).

    A cell (suite, task, method[/variant]) fails when it has fewer distinct seeds than ``min_seeds``
    (also when a method's main column lacks a task the suite has, or a requested cell is missing),
    repeats a seed, mixes env versions, budgets, step counts, agents or backbones, or holds a run that
    did not finish (no ``summary.json``) or did not reach ``at_step``. A suite whose cells each agree
    but differ from each other in env version or budget fails too. ``methods`` names columns
    (``mvr`` or ``mvr/w-o-reg``).
    """
    records = load_runs(runs) if isinstance(runs, (str, Path)) else list(runs)
    catalog = Catalog.from_runs(records)
    selected = [r for r in records
                if (suites is None or r.suite in suites) and (tasks is None or r.task in tasks)
                and (methods is None or r.label in methods or r.method in methods)]
    problems: list[str] = []
    if not selected:
        problems.append(f"no runs match suites={list(suites) if suites else 'any'}, "
                        f"tasks={list(tasks) if tasks else 'any'}, methods={list(methods) if methods else 'any'} "
                        f"(found {len(records)} runs)")
    for (suite, task), facts in sorted(Catalog.from_runs(selected).conflicts.items()):
        shown = "; ".join(f"metric {m}, max_return {mx}, success_bar {b} ({', '.join(map(str, paths))})"
                          for (m, mx, b), paths in facts.items())
        problems.append(f"{suite}/{task}: runs record different task facts: {shown}")
    for suite, cells in sorted(group_runs(selected).items()):
        present = {t for t, _ in cells}
        known = present | set(catalog.suite_tasks(suite))
        suite_tasks = catalog.order_tasks(suite, present if tasks is None else {t for t in tasks if t in known})
        main = {lab for _, lab in cells if "/" not in lab}
        wanted = set(cells)
        if min_seeds is not None:
            wanted |= {(t, lab) for t in suite_tasks for lab in (methods or main) if "/" not in lab or methods}
        per_cell_attrs: dict[str, dict[object, list[str]]] = {"env version": defaultdict(list),
                                                                "budget": defaultdict(list)}
        mixed_attr: set[str] = set()
        for task, lab in sorted(wanted, key=lambda k: (suite_tasks.index(k[0]) if k[0] in suite_tasks else 99,
                                                        _label_key(k[1], catalog))):
            name = f"{suite}/{task}/{lab}"
            group = cells.get((task, lab), [])
            seeds = [r.seed for r in group]
            distinct = sorted(set(seeds))
            if min_seeds is not None and len(distinct) < min_seeds:
                have = f" ({', '.join(map(str, distinct))})" if distinct else ""
                problems.append(f"{name}: {len(distinct)} seed(s){have}, fewer than the {min_seeds} asked for")
            dup = sorted({s for s in seeds if seeds.count(s) > 1})
            if dup:
                where = ", ".join(str(r.path) for r in group if r.seed in dup)
                problems.append(f"{name}: seed(s) {', '.join(map(str, dup))} appear more than once ({where})")
            if not group:
                continue
            for attr, get in _CELL_ATTRS.items():
                values: dict[object, list[str]] = defaultdict(list)
                for r in group:
                    values[get(r)].append(f"seed {r.seed}")
                if len(values) > 1:
                    problems.append(f"{name} mixes {attr}s: {_fmt_values(values)}")
                    mixed_attr.add(attr)
                elif attr in per_cell_attrs:
                    per_cell_attrs[attr][next(iter(values))].append(f"{task}/{lab}")
            for r in group:
                who = f"{name} seed {r.seed}"
                if not r.evals and not (r.summary or {}).get("final"):
                    problems.append(f"{who}: no evaluations yet (empty or missing {r.path / 'eval.csv'})")
                elif at_step is not None:
                    if r.last_step is None or r.last_step < at_step:
                        problems.append(f"{who}: evaluated only up to step {r.last_step}, below at_step {at_step}")
                elif require_complete and not r.complete:
                    problems.append(f"{who}: incomplete (no summary.json); last evaluation at step "
                                    f"{r.last_step} of {r.steps}")
        for attr, values in per_cell_attrs.items():
            if attr not in mixed_attr and len(values) > 1:
                problems.append(f"suite {suite} mixes {attr}s across cells: {_fmt_values(values)}")
    if raise_on_problems and problems:
        raise ReportCheckError(problems)
    return problems


# ---------------------------------------------------------------- tables

def results_table(
    suite: str,
    cells: dict[tuple[str, str], list[RunRecord]],
    labels: Sequence[str],
    catalog: Catalog,
    at_step: int | None = None,
    ddof: int = 0,
    ties: Ties = "min",
    name: str | None = None,
) -> ResultTable:
    """Per-task mean ± std over seeds of each column's scores, with bars, bold and average ranks."""
    tasks = catalog.order_tasks(suite, {t for t, lab in cells if lab in labels})
    infos = {t: catalog.info(suite, t) for t in tasks}
    metrics = {i["metric"] for i in infos.values()}
    if len(metrics) > 1:
        raise ValueError(f"suite {suite} mixes task metrics {sorted(metrics)}; one table needs one metric")
    metric = metrics.pop() if metrics else "return"
    columns, table_cells = [], {}
    for lab in labels:
        group_all = [r for (t, lb), g in cells.items() if lb == lab for r in g]
        if not group_all:
            continue
        method, _, variant = lab.partition("/")
        columns.append(Column(key=lab, title=column_title(group_all), method=method, variant=variant or None))
        for t in tasks:
            scored = _scores(cells.get((t, lab), []), at_step)
            if not scored:
                continue
            values = [metric_value(s, infos[t]) for _, s, _ in scored]
            mean, std = mean_std(values, ddof)
            steps = [st for _, _, st in scored if st is not None]
            table_cells[(t, lab)] = Cell(mean=mean, std=std, n=len(values), seeds=tuple(r.seed for r, _, _ in scored),
                                         step=max(steps) if steps else None)
    what = "final return" if metric == "return" else "final success rate"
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
    return finalize(table)


def _normalised_per_task(
    cells: dict[tuple[str, str], list[RunRecord]], lab: str, tasks: Sequence[str], suite: str,
    catalog: Catalog, at_step: int | None,
) -> tuple[list[np.ndarray], list[str]]:
    per_task, used = [], []
    for t in tasks:
        info = catalog.info(suite, t)
        vals = [catalog.normalise(metric_value(s, info), suite, t) for _, s, _ in _scores(cells.get((t, lab), []),
                                                                                             at_step)]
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
) -> SuiteReport:
    """Main table, variants table, aggregates (IQM, mean, optimality gap) and MVR-normalised ablation of a suite."""
    labels = order_labels((lab for _, lab in cells), catalog)
    main = [lab for lab in labels if "/" not in lab]
    variants = [lab for lab in labels if "/" in lab]
    table = results_table(suite, cells, main or labels, catalog, at_step, ddof, ties, name=f"{suite}_results")
    rep = SuiteReport(suite=suite, table=table)
    if with_references:
        rep.with_references = place_references(table, with_references)
        rep.with_references.name = f"{suite}_with_references"
        rep.with_references.notes.append("Reference columns are not bold and not ranked; ranks are among ours.")
    if variants and main:
        bases = [lab for lab in main if any(v.startswith(lab + "/") for v in variants)]
        rep.variants = results_table(suite, cells, bases + variants, catalog, at_step, ddof, ties,
                                     name=f"{suite}_variants")
    # aggregates over normalised scores
    all_tasks = table.tasks
    rows = []
    for lab in main or labels:
        per_task, used = _normalised_per_task(cells, lab, all_tasks, suite, catalog, at_step)
        if not per_task:
            continue
        ivs = aggregate_intervals(per_task, reps=reps, seed=seed)
        title = next(c.title for c in table.columns if c.key == lab)
        rep.aggregates[title] = ivs
        rows.append([title, str(sum(len(a) for a in per_task)), f"{len(used)}/{len(all_tasks)}",
                     _fmt_iv(ivs["iqm"]), _fmt_iv(ivs["mean"]), _fmt_iv(ivs["optimality_gap"])])
    if rows:
        norm = (DESCRIPTIONS[catalog.normalisation] if table.metric == "return" else "success rate")
        rep.aggregate_table = SimpleTable(
            name=f"{suite}_aggregates",
            header=["Method", "Runs", "Tasks", "IQM [95% CI]", "Mean [95% CI]", "Optimality gap [95% CI]"],
            rows=rows,
            notes=[f"Normalised score: {norm}. IQM pools all runs (25% trimmed each side); mean and optimality "
                   f"gap (gamma = 1: {GAP_THRESHOLD[catalog.normalisation] if table.metric == 'return' else 'success'}"
                   f") average per-task means; 95% percentile intervals from a stratified bootstrap "
                   f"({reps} resamples of runs within each task, seed {seed})."],
            caption=f"{suite}: aggregate normalised scores",
        )
    # ablation normalised by the base method (the paper's ablation figure: MVR)
    base_title = catalog.method_title(ABLATION_BASE)
    abl = [v for v in variants if v.startswith(ABLATION_BASE + "/")]
    if abl and ABLATION_BASE in main:
        base_cells = {t: table.cells.get((t, ABLATION_BASE)) for t in all_tasks}
        vt = rep.variants
        for t in catalog.order_tasks(suite, {t for (t, lab) in cells if lab in abl}):
            base = base_cells.get(t)
            if base is None or base.mean == 0 or vt is None:
                continue
            row = {}
            for v in abl:
                c = vt.cells.get((t, v))
                if c is not None:
                    row[v.partition("/")[2]] = (c.mean / base.mean, None if c.std is None else c.std / abs(base.mean))
            if row:
                rep.ablation[t] = row
        if rep.ablation:
            names = sorted({v for r in rep.ablation.values() for v in r})
            arows = [[catalog.title(suite, t)] + [_fmt_ratio(rep.ablation[t].get(v)) for v in names]
                     for t in rep.ablation]
            means = [np.mean([rep.ablation[t][v][0] for t in rep.ablation if v in rep.ablation[t]]) for v in names]
            arows.append(["Mean over tasks"] + [f"{m:.2f}" for m in means])
            rep.ablation_table = SimpleTable(
                name=f"{suite}_ablation", header=["Task"] + names, rows=arows,
                notes=[f"Each variant's mean score divided by {base_title}'s mean on the same task (1.00 = as good "
                       f"as {base_title}); ± is the variant's std divided by {base_title}'s mean."],
                caption=f"{suite}: ablations normalised by {base_title}",
            )
    return rep


def _fmt_ratio(x: tuple[float, float | None] | None) -> str:
    if x is None:
        return "—"
    return f"{x[0]:.2f}" if x[1] is None else f"{x[0]:.2f} ± {x[1]:.2f}"


# ---------------------------------------------------------------- plots

def _suite_plots(
    rep: SuiteReport, cells: dict[tuple[str, str], list[RunRecord]], catalog: Catalog,
    out_dir: Path, formats: Sequence[str], at_step: int | None, reps: int, seed: int,
) -> list[Path]:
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
        per_task, _ = _normalised_per_task(cells, col.key, table.tasks, suite, catalog, at_step)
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
                                     title=f"{suite}: ablations normalised by "
                                           f"{catalog.method_title(ABLATION_BASE)}")
    return paths


# ---------------------------------------------------------------- report

GAP_THRESHOLD = {"max-return": "max_return", "random-success": "the success bar"}
"""What a normalised score of 1 (the optimality gap's threshold) is under each normalisation."""

def _normalise_formats(formats: Iterable[str]) -> list[str]:
    out = []
    for f in formats:
        f = _FORMAT_ALIASES.get(f, f)
        if f not in FORMATS:
            raise ValueError(f"unknown report format {f!r}; valid: {', '.join(FORMATS)}")
        if f not in out:
            out.append(f)
    return out


def _runs_csv(runs: Sequence[RunRecord], at_step: int | None, catalog: Catalog) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["suite", "task", "method", "variant", "seed", "score_step", "return_mean", "success_rate", "score",
                "normalised", "complete", "budget", "steps", "env_version", "agent", "backbone", "git_commit", "path"])
    for r in runs:
        s = run_score(r, at_step)
        info = r.info
        value = metric_value(s, info) if s else None
        w.writerow([r.suite, r.task, r.method, r.variant or "", r.seed, s.step if s else "",
                    s.return_mean if s else "", s.success_rate if s else "", "" if value is None else value,
                    "" if value is None else catalog.normalise(value, r.suite, r.task), int(r.complete), r.budget,
                    r.steps, r.env_version or "", r.agent or "", r.backbone or "", r.git_commit or "", r.path])
    return buf.getvalue()


def _long_csv(rows: list[dict[str, object]]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(LONG_TABLE_COLUMNS), lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    return buf.getvalue()


def build_report(
    runs_dir: Path,
    out_dir: Path | None,
    formats: Sequence[str] = ("md",),
    with_references: str | None = None,
    check: bool = False,
    min_seeds: int | None = None,
    *,
    at_step: int | None = None,
    ddof: int = 0,
    ties: Ties = "min",
    reps: int = 2000,
    seed: int = 0,
    normalisation: str = "max-return",
) -> ReportResult:
    """Load every run under ``runs_dir``, compute the report and write it to ``out_dir`` in ``formats``.

    ``with_references`` names published reference sets to place beside ours (``paper``, ``tdmpc2``,
    ``humanoidbench``, ``simbav2``, ``published``, ``all``, ids, or a comma list). With ``check`` the
    problems of ``check_runs`` raise ``ReportCheckError`` before anything is written; without it they
    are listed in the report. ``out_dir=None`` writes nothing (Markdown is still returned). ``normalisation``
    (`reports.normalisation.NORMALISATIONS`) turns returns into the aggregates' and profiles' scores.
    """
    check_normalisation(normalisation)
    fmts = _normalise_formats(formats)
    if out_dir is None and any(f in ("png", "pdf") for f in fmts):
        raise ValueError("plots (png/pdf) need an out_dir to be written to")
    if with_references:
        resolve_reference_names(with_references)  # fail early on a bad name
    runs = load_runs(runs_dir)
    catalog = Catalog.from_runs(runs)
    catalog.normalisation = normalisation
    problems = check_runs(runs, min_seeds=min_seeds, at_step=at_step)
    if check and problems:
        raise ReportCheckError(problems)

    grouped = group_runs(runs)
    suites = {s: build_suite(s, grouped[s], catalog, at_step=at_step, with_references=with_references, ddof=ddof,
                             ties=ties, reps=reps, seed=seed) for s in sorted(grouped)}

    texts: dict[str, str] = {}  # file name -> content
    md = [f"# Report: {runs_dir}", "",
          f"{len(runs)} runs in {len(suites)} suite(s). Score of a run: "
          + (f"its last evaluation at or before step {at_step}." if at_step is not None
             else "its last evaluation (eval.csv; summary.json's final when eval.csv is empty).")
          + f" Normalised returns: {DESCRIPTIONS[normalisation]}.", ""]
    md += ["## Checks", ""]
    md += [f"- {p}" for p in problems] if problems else ["All checks passed"
                                                         + (f" (>= {min_seeds} seeds per cell)." if min_seeds else ".")]
    md.append("")
    plot_paths: dict[str, list[Path]] = {}
    if out_dir is not None and any(f in ("png", "pdf") for f in fmts):
        out_dir.mkdir(parents=True, exist_ok=True)
        pf = [f for f in fmts if f in ("png", "pdf")]
        for s, rep in suites.items():
            plot_paths[s] = _suite_plots(rep, grouped[s], catalog, out_dir, pf, at_step, reps, seed)
    for s, rep in suites.items():
        md += [f"## {s}", "", "### Per-task results", "", render(rep.with_references or rep.table, "md")]
        tables: list[ResultTable | SimpleTable] = [rep.table]
        if rep.with_references:
            tables.append(rep.with_references)
        if rep.aggregate_table:
            md += ["### Aggregates", "", rep.aggregate_table.to_markdown()]
            tables.append(rep.aggregate_table)
        if rep.variants:
            md += ["### Variants", "", render(rep.variants, "md")]
            tables.append(rep.variants)
        if rep.ablation_table:
            md += [f"### Ablations normalised by {catalog.method_title(ABLATION_BASE)}", "",
                   rep.ablation_table.to_markdown()]
            tables.append(rep.ablation_table)
        pngs = [p for p in plot_paths.get(s, []) if p.suffix == ".png"]
        if pngs:
            md += ["### Plots", ""] + [f"![{p.stem}]({p.name})" for p in pngs] + [""]
        for t in tables:
            if "latex" in fmts:
                texts[f"{t.name}.tex"] = render(t, "latex")
            if "csv" in fmts:
                texts[f"{t.name}.csv"] = render(t, "csv")
    if with_references:
        md += ["## References", ""]
        for ref_id in resolve_reference_names(with_references):
            ref = load_reference(ref_id)
            shown = ref.suite in suites
            flag = "" if ref.comparable else " Not strictly comparable (†)."
            md.append(f"- **{ref.title}** ({ref.id}{'' if shown else ', no runs of this suite'}): {ref.source}. "
                      f"Environment: {ref.env_version}.{flag}")
        md.append("")
    markdown = "\n".join(md)
    paths: list[Path] = [p for ps in plot_paths.values() for p in ps]
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        if "md" in fmts:
            texts["report.md"] = markdown
        if "csv" in fmts:
            texts["runs.csv"] = _runs_csv(runs, at_step, catalog)
            texts["long_table.csv"] = _long_csv(long_table(runs))
        for name, text in texts.items():
            path = out_dir / name
            path.write_text(text, encoding="utf-8")
            paths.append(path)
    return ReportResult(markdown=markdown, paths=paths, suites=suites, problems=problems, runs=len(runs))
