"""Load run directories into records and one long table (one row per evaluation), and pick each run's score.

A run directory is ``<root>/<suite>/<task>/<method>[/<variant>]/seed<k>/`` and is recognised by its
``config.json``; ``meta.json``, ``eval.csv`` and ``summary.json`` sit beside it (``summary.json`` only
once the run completed). The *final score* of a run is its last ``eval.csv`` row (the summary's
``final`` block when ``eval.csv`` has no rows); ``at_step`` selects the last row at or before a step.
"""

from __future__ import annotations

import csv
import functools
import json
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, TypedDict

import numpy as np


class TaskInfo(TypedDict):
    """The facts about a task that reports need: headline metric, largest return and success bar."""

    metric: Literal["return", "success"]
    max_return: float | None
    success_bar: float | None


TaskInfoFn = Callable[[str, str], TaskInfo]
"""``task_info(suite, task) -> TaskInfo``: the hook through which reports learn task facts."""

HUMANOID_TASKS = (
    "walk", "run", "stair", "slide", "stand", "sit_simple", "sit_hard", "balance_simple", "balance_hard",
)
"""The humanoid suite in the paper's Table 1 order: four dynamic tasks, then five static ones."""
HUMANOID_GROUPS = (HUMANOID_TASKS[:4], HUMANOID_TASKS[4:])
"""Dynamic and static humanoid tasks; tables put a rule between the two groups as the paper does."""
HUMANOID_BARS = {
    "stand": 800.0, "walk": 700.0, "run": 700.0, "stair": 700.0, "slide": 700.0,
    "sit_simple": 750.0, "sit_hard": 750.0, "balance_simple": 800.0, "balance_hard": 800.0,
}
"""HumanoidBench success thresholds (the paper's Table 1 'Success' column)."""
CW10_TASKS = (
    "hammer", "push-wall", "faucet-close", "push-back", "stick-pull",
    "handle-press-side", "push", "shelf-place", "window-close", "peg-unplug-side",
)
"""Continual World's CW10 in its canonical (and the paper's Table 2) order."""

TASK_ORDER: dict[str, tuple[str, ...]] = {"humanoid": HUMANOID_TASKS, "cw10": CW10_TASKS}
"""Canonical task order per suite; tasks not listed follow alphabetically."""
TASK_GROUPS: dict[str, tuple[tuple[str, ...], ...]] = {"humanoid": HUMANOID_GROUPS}
"""Task groups separated by a rule in LaTeX tables."""

BUILTIN_TASK_INFO: dict[tuple[str, str], TaskInfo] = {
    **{("humanoid", t): TaskInfo(metric="return", max_return=1000.0, success_bar=HUMANOID_BARS[t])
       for t in HUMANOID_TASKS},
    **{("cw10", t): TaskInfo(metric="success", max_return=None, success_bar=None) for t in CW10_TASKS},
}
"""Task facts used when the ``tasks`` package is not importable or does not know a task."""


def builtin_task_info(suite: str, task: str) -> TaskInfo:
    """Task facts from the built-in constants for the humanoid and cw10 suites; unknown names fail clearly."""
    try:
        return BUILTIN_TASK_INFO[(suite, task)]
    except KeyError:
        known = sorted({s for s, _ in BUILTIN_TASK_INFO})
        if suite not in known:
            raise KeyError(f"no task facts for suite {suite!r}; built-in suites: {', '.join(known)} "
                           "(pass task_info= to report other suites)") from None
        tasks = [t for s, t in BUILTIN_TASK_INFO if s == suite]
        raise KeyError(f"no task facts for {suite} task {task!r}; valid {suite} tasks: {', '.join(tasks)}") from None


@functools.lru_cache(maxsize=1)
def _tasks_get_task() -> Callable[[str, str], Any] | None:
    """``tasks.get_task`` if the tasks package imports here, else None (reports must work without simulators)."""
    try:
        from tasks import get_task
    except Exception:  # noqa: BLE001  (any import failure means: fall back to the built-in constants)
        return None
    return get_task


def default_task_info(suite: str, task: str) -> TaskInfo:
    """Task facts from the ``tasks`` registry (TaskSpec.metric/max_return/success_bar), else the built-ins."""
    get_task = _tasks_get_task()
    if get_task is not None:
        try:
            spec = get_task(suite, task)
        except Exception:  # noqa: BLE001  (suite not registered yet: use the constants)
            spec = None
        if spec is not None:
            return TaskInfo(metric=spec.metric, max_return=spec.max_return, success_bar=spec.success_bar)
    return builtin_task_info(suite, task)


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

    @property
    def label(self) -> str:
        """The column a run belongs to: ``method`` or ``method/variant``."""
        return self.method if not self.variant else f"{self.method}/{self.variant}"

    @property
    def complete(self) -> bool:
        """True once the training loop wrote ``summary.json`` with ``complete: true``."""
        return bool(self.summary and self.summary.get("complete"))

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


def _float(value: str | None) -> float:
    if value is None or value.strip() == "":
        return math.nan
    return float(value)


def read_eval_csv(path: Path) -> list[EvalRow]:
    """Rows of an ``eval.csv`` sorted by step; unknown extra columns are ignored, a missing file gives []."""
    if not path.is_file():
        return []
    with path.open(newline="") as fh:
        reader = csv.DictReader(fh)
        missing = [c for c in ("step", "return_mean") if c not in (reader.fieldnames or [])]
        if missing:
            raise ValueError(f"{path}: missing column(s) {', '.join(missing)}; header is {reader.fieldnames}")
        rows = []
        for line, rec in enumerate(reader, start=2):
            try:
                rows.append(EvalRow(
                    step=int(float(rec["step"])),
                    return_mean=_float(rec.get("return_mean")),
                    return_std=_float(rec.get("return_std")),
                    success_rate=_float(rec.get("success_rate")),
                    episodes=int(float(rec["episodes"])) if rec.get("episodes") else 0,
                ))
            except (TypeError, ValueError) as exc:
                raise ValueError(f"{path}:{line}: cannot parse row {rec} ({exc})") from None
    return sorted(rows, key=lambda r: r.step)


def load_run(run_dir: Path) -> RunRecord:
    """Read one run directory (``config.json`` required; ``meta.json``, ``eval.csv``, ``summary.json`` optional).

    ``steps`` may be null in the config (left to the budget): the summary's ``steps`` is used then;
    ``backbone`` is read from the top level or, failing that, from ``vlm.backbone``.
    """
    cfg_path = run_dir / "config.json"
    cfg = _read_json(cfg_path)
    missing = [k for k in REQUIRED_CONFIG_KEYS if k not in cfg]
    if missing:
        raise ValueError(f"{cfg_path}: missing key(s) {', '.join(missing)} (needs {', '.join(REQUIRED_CONFIG_KEYS)})")
    meta = _read_json(run_dir / "meta.json") if (run_dir / "meta.json").is_file() else {}
    summary = _read_json(run_dir / "summary.json") if (run_dir / "summary.json").is_file() else None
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
        variant=cfg.get("variant") or None,
        seed=int(cfg["seed"]),
        steps=None if steps is None else int(steps),
        budget=str(cfg["budget"]),
        agent=agent_name,
        backbone=cfg.get("backbone", vlm.get("backbone")),
        env_version=meta.get("env_version"),
        versions=dict(meta.get("versions") or {}),
        git_commit=meta.get("git_commit"),
        evals=read_eval_csv(run_dir / "eval.csv"),
        summary=summary,
        config=cfg,
    )


def load_runs(root: Path | str) -> list[RunRecord]:
    """Every run directory under ``root`` (found by its ``config.json``, outermost only), sorted by path."""
    root = Path(root)
    if not root.exists():
        raise FileNotFoundError(f"runs directory {root} does not exist")
    if not root.is_dir():
        raise NotADirectoryError(f"runs directory {root} is not a directory")
    dirs = sorted(p.parent for p in root.rglob("config.json"))
    found = set(dirs)
    # a config.json below a run directory (a checkpoint, a model cache) belongs to that run, not a new one
    runs = [load_run(d) for d in dirs if not any(a in found for a in d.parents)]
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


def metric_value(score: Score, info: TaskInfo) -> float:
    """The task's headline value of a score: return for return tasks, success rate for success tasks."""
    return score.return_mean if info["metric"] == "return" else score.success_rate


def normalised(value: float, info: TaskInfo) -> float:
    """Normalised score: return / max_return for return tasks, success rate as is; NaN without max_return."""
    if info["metric"] == "success":
        return value
    if not info["max_return"]:
        return math.nan
    return value / info["max_return"]


def long_table(runs: Iterable[RunRecord], task_info: TaskInfoFn | None = None) -> list[dict[str, Any]]:
    """One dict per (run, evaluation) with identity, provenance, raw and normalised values."""
    info_fn = task_info or default_task_info
    rows: list[dict[str, Any]] = []
    for run in runs:
        info = info_fn(run.suite, run.task)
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


def order_tasks(suite: str, tasks: Iterable[str]) -> list[str]:
    """Tasks in the suite's canonical order, unknown ones alphabetically after."""
    canon = TASK_ORDER.get(suite, ())
    tasks = set(tasks)
    return [t for t in canon if t in tasks] + sorted(tasks - set(canon))


def curve(runs: Sequence[RunRecord], info: TaskInfo) -> tuple[np.ndarray, np.ndarray]:
    """Learning curves of several seeds: ``steps[S]`` and ``values[seeds, S]`` (NaN where a seed lacks a step)."""
    steps = np.array(sorted({ev.step for r in runs for ev in r.evals}), dtype=np.int64)
    values = np.full((len(runs), len(steps)), np.nan)
    index = {int(s): i for i, s in enumerate(steps)}
    for k, r in enumerate(runs):
        for ev in r.evals:
            values[k, index[ev.step]] = ev.return_mean if info["metric"] == "return" else ev.success_rate
    return steps, values
