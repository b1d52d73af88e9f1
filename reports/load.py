"""Load run directories into records and one long table (one row per evaluation), and pick each run's score.

A run directory is ``<root>/<suite>/<task>/<method>[/<variant>]/seed<k>/`` and is recognised by its
``config.json``; ``meta.json``, ``eval.csv`` and ``summary.json`` sit beside it (``summary.json`` only
once the run completed). The *final score* of a run is its last ``eval.csv`` row (the summary's
``final`` block when ``eval.csv`` has no rows); ``at_step`` selects the last row at or before a step.

Everything reports know about tasks and methods comes from ``meta.json`` (schema 2): its ``task`` entry
(metric, max_return, success_bar, title, group, suite_tasks ...) and its ``method`` entry (title, column
order, variant, sweep label, column). A run directory without them fails with one line naming it and the
command that adds them (``python -m harness.migrate``); reports import neither ``tasks`` nor ``methods``.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, TypedDict

import numpy as np

from core.run_format import (
    CONFIG_FILE,
    EVAL_FILE,
    META_FILE,
    META_METHOD_KEYS,
    META_TASK_KEYS,
    SUMMARY_FILE,
    SUMMARY_NO_OP,
    read_table,
)
from reports.normalisation import normalise


class TaskInfo(TypedDict):
    """The facts about a task that scores need: headline metric, largest return and success bar."""

    metric: Literal["return", "success"]
    max_return: float | None
    success_bar: float | None


TaskInfoFn = Callable[[str, str], TaskInfo]
"""``task_info(suite, task) -> TaskInfo``: how tables learn task facts (``Catalog.info``)."""

MIGRATE_HINT = "python -m harness.migrate"
"""The command that adds the task and method entries to run directories whose meta.json is schema 1."""


class MetaError(ValueError):
    """A run directory whose ``meta.json`` lacks the task or method facts reports read."""


@dataclass(frozen=True)
class EvalRow:
    """One evaluation of a run: environment step, mean/std return, success rate and episode count."""

    step: int
    return_mean: float
    return_std: float
    success_rate: float
    episodes: int


@dataclass
class RunRecord:
    """One run directory: its identity (suite, task, method, variant, seed), provenance and evaluations."""

    path: Path
    suite: str
    task: str
    method: str
    variant: str | None
    seed: int
    steps: int | None
    """Total env steps from the config (None when the config leaves it to the budget and no summary says)."""
    budget: str
    agent: str | None
    backbone: str | None
    env_version: str | None
    versions: dict[str, Any]
    git_commit: str | None
    evals: list[EvalRow]
    summary: dict[str, Any] | None
    config: dict[str, Any] = field(repr=False, default_factory=dict)
    task_facts: dict[str, Any] = field(repr=False, default_factory=dict)
    """meta.json's ``task`` entry: metric, max_return, success_bar, title, domain, group, suite_tasks, ..."""
    method_facts: dict[str, Any] = field(repr=False, default_factory=dict)
    """meta.json's ``method`` entry: name, title, order (column order), variant, label, column."""

    @property
    def label(self) -> str:
        """The column a run belongs to: ``method`` or ``method/variant`` (variant: the method's variant and the
        sweep label joined as in the run directory, ``views-2+w=0.5``)."""
        return self.method if not self.variant else f"{self.method}/{self.variant}"

    @property
    def info(self) -> TaskInfo:
        """The task facts scores need, from meta.json."""
        f = self.task_facts
        return TaskInfo(metric=f["metric"], max_return=f["max_return"], success_bar=f["success_bar"])

    @property
    def method_title(self) -> str:
        """The method's report title as registered (``MVR``, ``TQC`` for task-only)."""
        return str(self.method_facts.get("title") or self.method)

    @property
    def method_order(self) -> int:
        """The method's registration order: the column order of tables."""
        return int(self.method_facts.get("order", 1 << 30))

    @property
    def complete(self) -> bool:
        """True once the training loop wrote ``summary.json`` with ``complete: true``."""
        return bool(self.summary and self.summary.get("complete"))

    @property
    def no_op(self) -> str | None:
        """Why the run's VLM reward never acted (summary.json's `SUMMARY_NO_OP`), None for a run that acted."""
        reason = (self.summary or {}).get(SUMMARY_NO_OP)
        if reason is None or reason is False:
            return None
        return reason if isinstance(reason, str) and reason.strip() else "no reason recorded"

    @property
    def last_step(self) -> int | None:
        """Step of the last evaluation (or the summary's steps when there is none)."""
        if self.evals:
            return self.evals[-1].step
        if self.summary and "steps" in self.summary:
            return int(self.summary["steps"])
        return None


@dataclass(frozen=True)
class Score:
    """The score picked for one run: the step it comes from, return and success rate."""

    step: int | None
    return_mean: float
    success_rate: float


REQUIRED_CONFIG_KEYS = ("suite", "task", "method", "seed", "budget")


def _read_json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a JSON object, got {type(data).__name__}")
    return data


def read_eval_csv(path: Path) -> list[EvalRow]:
    """Rows of an ``eval.csv`` sorted by step, read with the run format's one table reader (a damaged line is a
    one-line ValueError); unknown extra columns are ignored, a missing file gives []."""
    if not path.is_file():
        return []
    header = path.read_text().partition("\n")[0]
    fields = next(csv.reader([header]), [])
    missing = [c for c in ("step", "return_mean") if c not in fields]
    if missing:
        raise ValueError(f"{path}: missing column(s) {', '.join(missing)}; header is {fields}")
    rows = [EvalRow(step=int(r["step"]), return_mean=r.get("return_mean", math.nan),
                    return_std=r.get("return_std", math.nan), success_rate=r.get("success_rate", math.nan),
                    episodes=int(r.get("episodes", 0))) for r in read_table(path)]
    return sorted(rows, key=lambda r: r.step)


def _meta_entries(
    run_dir: Path, meta: dict[str, Any] | None, root: Path | None,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The ``task`` and ``method`` entries of a run's meta.json; a clear one-line error where they are missing."""
    where = run_dir / META_FILE
    fix = f"add them with `{MIGRATE_HINT} {root or run_dir}` (or rerun the run with --force)"
    if meta is None:
        raise MetaError(f"{run_dir}: no meta.json, so no task facts (metric, max_return, success_bar) to report; "
                        f"{fix}")
    entries = []
    for key, required in (("task", META_TASK_KEYS), ("method", META_METHOD_KEYS)):
        entry = meta.get(key)
        if not isinstance(entry, dict):
            raise MetaError(f"{where}: no {key!r} entry (written before meta schema 2, which records the task "
                            f"facts and method title reports read); {fix}")
        missing = [k for k in required if k not in entry]
        if missing:
            raise MetaError(f"{where}: {key!r} entry lacks {', '.join(missing)}; {fix}")
        entries.append(entry)
    task, method = entries
    if task["metric"] not in ("return", "success"):
        raise MetaError(f"{where}: task metric {task['metric']!r} is neither 'return' nor 'success'")
    return task, method


def load_run(run_dir: Path, root: Path | None = None) -> RunRecord:
    """Read one run directory (``config.json`` and ``meta.json`` required; ``eval.csv``, ``summary.json`` optional).

    Task facts and the method's title, column order and column name come from ``meta.json``'s ``task`` and
    ``method`` entries (reports import neither tasks nor methods). ``steps`` may be null in the config (left to
    the budget): the summary's ``steps`` is used then; ``backbone`` is read from the top level or, failing that,
    from ``vlm.backbone``. ``root`` (the runs directory) only words the error of a run without those entries.
    """
    cfg_path = run_dir / CONFIG_FILE
    cfg = _read_json(cfg_path)
    missing = [k for k in REQUIRED_CONFIG_KEYS if k not in cfg]
    if missing:
        raise ValueError(f"{cfg_path}: missing key(s) {', '.join(missing)} (needs {', '.join(REQUIRED_CONFIG_KEYS)})")
    meta = _read_json(run_dir / META_FILE) if (run_dir / META_FILE).is_file() else None
    task_facts, method_facts = _meta_entries(run_dir, meta, root)
    meta = meta or {}
    summary = _read_json(run_dir / SUMMARY_FILE) if (run_dir / SUMMARY_FILE).is_file() else None
    agent = cfg.get("agent")
    agent_name = agent.get("name") if isinstance(agent, dict) else agent
    vlm: dict[str, Any] = cfg["vlm"] if isinstance(cfg.get("vlm"), dict) else {}
    steps = cfg.get("steps")
    if steps is None and summary and summary.get("steps") is not None:
        steps = summary["steps"]
    return RunRecord(
        path=run_dir,
        suite=str(cfg["suite"]),
        task=str(cfg["task"]),
        method=str(cfg["method"]),
        variant=method_facts.get("column") or None,
        seed=int(cfg["seed"]),
        steps=None if steps is None else int(steps),
        budget=str(cfg["budget"]),
        agent=agent_name,
        backbone=cfg.get("backbone", vlm.get("backbone")),
        env_version=meta.get("env_version"),
        versions=dict(meta.get("versions") or {}),
        git_commit=meta.get("git_commit"),
        evals=read_eval_csv(run_dir / EVAL_FILE),
        summary=summary,
        config=cfg,
        task_facts=task_facts,
        method_facts=method_facts,
    )


def load_runs(root: Path | str) -> list[RunRecord]:
    """Every run directory under ``root`` (found by its ``config.json``, outermost only), sorted by path."""
    root = Path(root)
    if not root.exists():
        raise FileNotFoundError(f"runs directory {root} does not exist")
    if not root.is_dir():
        raise NotADirectoryError(f"runs directory {root} is not a directory")
    dirs = sorted(p.parent for p in root.rglob(CONFIG_FILE))
    found = set(dirs)
    # a config.json below a run directory (a checkpoint, a model cache) belongs to that run, not a new one
    runs = [load_run(d, root) for d in dirs if not any(a in found for a in d.parents)]
    if not runs:
        raise ValueError(f"no run directories under {root}: no config.json found "
                         "(expected <root>/<suite>/<task>/<method>[/<variant>]/seed<k>/config.json)")
    return runs


def run_score(run: RunRecord, at_step: int | None = None) -> Score | None:
    """The run's score: last eval row (or summary ``final``), or the last row at or before ``at_step``.

    None when the run has nothing to score (no evaluation yet, or none at or before ``at_step``).
    """
    if at_step is not None:
        rows = [r for r in run.evals if r.step <= at_step]
        if not rows:
            return None
        r = rows[-1]
        return Score(r.step, r.return_mean, r.success_rate)
    if run.evals:
        r = run.evals[-1]
        return Score(r.step, r.return_mean, r.success_rate)
    final = (run.summary or {}).get("final")
    if isinstance(final, dict):
        return Score(
            int(run.summary["steps"]) if run.summary and "steps" in run.summary else None,
            float(final.get("return_mean", math.nan)),
            float(final.get("success_rate", math.nan)),
        )
    return None


def task_score(score: Score, info: TaskInfo) -> float:
    """The task's headline value of a score: return for return tasks, success rate for success tasks."""
    return score.return_mean if info["metric"] == "return" else score.success_rate


def normalised(value: float, info: TaskInfo) -> float:
    """Normalised score: return / max_return for return tasks, success rate as is; NaN without max_return."""
    return normalise(value, info["metric"], info["max_return"], info["success_bar"])


def long_table(runs: Iterable[RunRecord], task_info: TaskInfoFn | None = None) -> list[dict[str, Any]]:
    """One dict per (run, evaluation) with identity, provenance, raw and normalised values; ``task_info``
    (``Catalog.info``, which applies a report's metric) gives the score's metric, else each run's own."""
    rows: list[dict[str, Any]] = []
    for run in runs:
        info = run.info if task_info is None else task_info(run.suite, run.task)
        for ev in run.evals:
            value = ev.return_mean if info["metric"] == "return" else ev.success_rate
            rows.append({
                "suite": run.suite, "task": run.task, "method": run.method, "variant": run.variant,
                "label": run.label, "seed": run.seed, "step": ev.step,
                "return_mean": ev.return_mean, "return_std": ev.return_std,
                "success_rate": ev.success_rate, "episodes": ev.episodes,
                "metric": info["metric"], "score": value, "normalised": normalised(value, info),
                "budget": run.budget, "run_steps": run.steps, "env_version": run.env_version,
                "agent": run.agent, "backbone": run.backbone, "complete": run.complete,
                "path": str(run.path),
            })
    return rows


LONG_TABLE_COLUMNS = (
    "suite", "task", "method", "variant", "label", "seed", "step", "return_mean", "return_std", "success_rate",
    "episodes", "metric", "score", "normalised", "budget", "run_steps", "env_version", "agent", "backbone",
    "complete", "path",
)


def curve(runs: Sequence[RunRecord], info: TaskInfo) -> tuple[np.ndarray, np.ndarray]:
    """Learning curves of several seeds: ``steps[S]`` and ``values[seeds, S]`` (NaN where a seed lacks a step)."""
    steps = np.array(sorted({ev.step for r in runs for ev in r.evals}), dtype=np.int64)
    values = np.full((len(runs), len(steps)), np.nan)
    index = {int(s): i for i, s in enumerate(steps)}
    for k, r in enumerate(runs):
        for ev in r.evals:
            values[k, index[ev.step]] = ev.return_mean if info["metric"] == "return" else ev.success_rate
    return steps, values
