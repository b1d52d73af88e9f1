"""Reports: run directories -> per-task tables, aggregates (IQM, bootstrap CIs), plots and published references.

Entry points: ``build_report`` (behind ``harness report``) and ``check_runs`` (behind ``--check``). Reports read
run directories only: task facts and method titles come from each run's ``meta.json``; nothing here imports
``tasks``, ``methods`` or ``harness``.
"""

from core.stats import (
    Interval,
    aggregate_intervals,
    aggregate_mean,
    average_ranks,
    iqm,
    optimality_gap,
    performance_profile,
    rank_rows,
    stratified_bootstrap_ci,
)
from reports.catalog import METRICS, Catalog
from reports.checks import ReportCheckError, check_runs
from reports.load import (
    MetaError,
    RunRecord,
    Score,
    TaskInfo,
    load_run,
    load_runs,
    long_table,
    normalised,
    run_score,
)
from reports.references import (
    REFERENCE_SETS,
    load_reference,
    place_references,
    reference_ids,
    reference_table,
)
from reports.report import FORMATS, ReportResult, build_report
from reports.suite import SuiteReport
from reports.tables import Cell, Column, ResultTable, render, to_csv, to_latex, to_markdown

__all__ = [
    "FORMATS", "METRICS", "REFERENCE_SETS", "Catalog", "Cell", "Column", "Interval", "MetaError", "ReportCheckError",
    "ReportResult", "ResultTable", "RunRecord", "Score", "SuiteReport", "TaskInfo", "aggregate_intervals",
    "aggregate_mean", "average_ranks", "build_report", "check_runs", "iqm",
    "load_reference", "load_run", "load_runs", "long_table", "normalised", "optimality_gap", "performance_profile",
    "place_references", "rank_rows", "reference_ids", "reference_table", "render", "run_score",
    "stratified_bootstrap_ci", "to_csv", "to_latex", "to_markdown",
]
