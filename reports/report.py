"""Build a whole report from a runs directory and write its files: report.md, the tables as LaTeX and CSV,
runs.csv, long_table.csv and the figures.

``build_report`` is the single entry point behind ``harness report``; ``check_runs`` (`reports.checks`) is the
gate behind ``harness report --check``. What a suite's tables hold is `reports.suite`; its figures,
`reports.suite_figures`.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from core.stats import Ties
from reports.catalog import Catalog
from reports.checks import ReportCheckError, check_runs
from reports.grouping import group_runs
from reports.load import LONG_TABLE_COLUMNS, RunRecord, load_runs, long_table, run_score, task_score
from reports.normalisation import DESCRIPTIONS, check_normalisation
from reports.references import load_reference, resolve_reference_names
from reports.suite import ABLATION_BASE, METRIC_TITLES, SuiteReport, build_suite
from reports.suite_figures import suite_plots
from reports.tables import ResultTable, SimpleTable, render

__all__ = ["FORMATS", "ReportCheckError", "ReportResult", "SuiteReport", "build_report", "check_runs"]

FORMATS = ("md", "latex", "csv", "png", "pdf")
"""Output formats: ``md`` report.md, ``latex`` .tex tables, ``csv`` tables and long tables, ``png``/``pdf`` plots."""
_FORMAT_ALIASES = {"markdown": "md", "tex": "latex"}


@dataclass
class ReportResult:
    """What ``build_report`` produced: the Markdown text, the files written and the computed tables."""

    markdown: str
    paths: list[Path]
    suites: dict[str, SuiteReport]
    problems: list[str]
    runs: int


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
                "normalised", "complete", "budget", "steps", "env_version", "agent", "backbone", "git_commit", "path",
                "metric", "no_op"])
    for r in runs:
        s = run_score(r, at_step)
        info = catalog.info(r.suite, r.task)
        value = task_score(s, info) if s else None
        w.writerow([r.suite, r.task, r.method, r.variant or "", r.seed, s.step if s else "",
                    s.return_mean if s else "", s.success_rate if s else "", "" if value is None else value,
                    "" if value is None else catalog.normalise(value, r.suite, r.task), int(r.complete), r.budget,
                    r.steps, r.env_version or "", r.agent or "", r.backbone or "", r.git_commit or "", r.path,
                    info["metric"], r.no_op or ""])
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
    metric: str = "auto",
) -> ReportResult:
    """Load every run under ``runs_dir``, compute the report and write it to ``out_dir`` in ``formats``.

    ``with_references`` names published reference sets to place beside ours (``paper``, ``tdmpc2``,
    ``humanoidbench``, ``simbav2``, ``published``, ``all``, ids, or a comma list). With ``check`` the
    problems of ``check_runs`` raise ``ReportCheckError`` before anything is written; without it they
    are listed in the report. ``out_dir=None`` writes nothing (Markdown is still returned). ``normalisation``
    (`reports.normalisation.NORMALISATIONS`) turns returns into the aggregates' and profiles' scores. ``metric``
    (`reports.catalog.METRICS`) scores tables, curves and aggregates on each task's own metric (``auto``), on
    episode returns (``return``: tasks without max_return then have no normalised aggregates) or on success
    rates (``success``: every task needs a success flag). Cells with fewer seeds than ``min_seeds`` (else than the
    fullest cell of their table), or holding runs whose VLM reward never acted, are marked in every output.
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
    catalog.use_metric(metric)
    problems = check_runs(runs, min_seeds=min_seeds, at_step=at_step)
    if check and problems:
        raise ReportCheckError(problems)

    grouped = group_runs(runs)
    suites = {s: build_suite(s, grouped[s], catalog, at_step=at_step, with_references=with_references, ddof=ddof,
                             ties=ties, reps=reps, seed=seed, min_seeds=min_seeds) for s in sorted(grouped)}

    texts: dict[str, str] = {}  # file name -> content
    md = [f"# Report: {runs_dir}", "",
          f"{len(runs)} runs in {len(suites)} suite(s). Score of a run: "
          + (f"its last evaluation at or before step {at_step}." if at_step is not None
             else "its last evaluation (eval.csv; summary.json's final when eval.csv is empty).")
          + f" Normalised returns: {DESCRIPTIONS[normalisation]}. Metric: "
          + ("each task's own." if metric == "auto" else f"{METRIC_TITLES[metric]} on every task."), ""]
    md += ["## Checks", ""]
    md += [f"- {p}" for p in problems] if problems else ["All checks passed"
                                                         + (f" (>= {min_seeds} seeds per cell)." if min_seeds else ".")]
    md.append("")
    plot_paths: dict[str, list[Path]] = {}
    if out_dir is not None and any(f in ("png", "pdf") for f in fmts):
        out_dir.mkdir(parents=True, exist_ok=True)
        pf = [f for f in fmts if f in ("png", "pdf")]
        for s, rep in suites.items():
            plot_paths[s] = suite_plots(rep, grouped[s], catalog, out_dir, pf, at_step, reps, seed, min_seeds)
    for s, rep in suites.items():
        what = METRIC_TITLES[rep.table.metric]
        pooled = f"normalised {what}" if rep.table.metric == "return" else what
        md += [f"## {s}", "", f"### Per-task results: {what}", "", render(rep.with_references or rep.table, "md")]
        tables: list[ResultTable | SimpleTable] = [rep.table]
        if rep.with_references:
            tables.append(rep.with_references)
        if rep.aggregate_table:
            md += [f"### Aggregates: {pooled}", "", rep.aggregate_table.to_markdown()]
            tables.append(rep.aggregate_table)
        elif rep.aggregate_note:
            md += [f"### Aggregates: {pooled}", "", rep.aggregate_note, ""]
        if rep.variants:
            md += [f"### Variants: {what}", "", render(rep.variants, "md")]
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
            texts["long_table.csv"] = _long_csv(long_table(runs, catalog.info))
        for name, text in texts.items():
            path = out_dir / name
            path.write_text(text, encoding="utf-8")
            paths.append(path)
    return ReportResult(markdown=markdown, paths=paths, suites=suites, problems=problems, runs=len(runs))
