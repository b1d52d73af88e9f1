"""Reports: run directories -> per-task tables, aggregates (IQM, bootstrap CIs), plots and published references.

Entry points: ``build_report`` (behind ``harness report``) and ``check_runs`` (behind ``--check``).
"""

from reports.load import (
    BUILTIN_TASK_INFO,
    RunRecord,
    Score,
    TaskInfo,
    builtin_task_info,
    default_task_info,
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
from reports.report import FORMATS, ReportCheckError, ReportResult, SuiteReport, build_report, check_runs
from reports.stats import (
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
from reports.tables import Cell, Column, ResultTable, render, to_csv, to_latex, to_markdown

__all__ = [
    "BUILTIN_TASK_INFO", "FORMATS", "REFERENCE_SETS", "Cell", "Column", "Interval", "ReportCheckError",
    "ReportResult", "ResultTable", "RunRecord", "Score", "SuiteReport", "TaskInfo", "aggregate_intervals",
    "aggregate_mean", "average_ranks", "build_report", "builtin_task_info", "check_runs", "default_task_info", "iqm",
    "load_reference", "load_run", "load_runs", "long_table", "normalised", "optimality_gap", "performance_profile",
    "place_references", "rank_rows", "reference_ids", "reference_table", "render", "run_score",
    "stratified_bootstrap_ci", "to_csv", "to_latex", "to_markdown",
]
