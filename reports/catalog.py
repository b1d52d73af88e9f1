"""What reports know about tasks and methods, gathered from the runs' ``meta.json`` (reports import neither)."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, cast

from reports.load import RunRecord, TaskInfo
from reports.normalisation import normalise, random_return

METRICS = ("auto", "return", "success")
"""What a report scores (``harness report --metric``): each task's own metric, episode returns, or success rates."""


def _facts_key(facts: dict[str, Any]) -> tuple[Any, ...]:
    return facts["metric"], facts["max_return"], facts["success_bar"]


@dataclass
class Catalog:
    """What reports know about tasks and methods, gathered from the runs' ``meta.json`` (never from imports).

    Per task the facts of its first run (by path) are used; ``conflicts`` lists tasks whose runs disagree on
    metric, max_return or success_bar. A suite's canonical task order is the ``suite_tasks`` list its runs
    recorded (the suite's tasks in the paper's table order), so a requested task without runs is still known.
    """

    tasks: dict[tuple[str, str], dict[str, Any]] = field(default_factory=dict)
    suites: dict[str, list[str]] = field(default_factory=dict)
    methods: dict[str, dict[str, Any]] = field(default_factory=dict)
    conflicts: dict[tuple[str, str], dict[tuple[Any, ...], list[Path]]] = field(default_factory=dict)
    normalisation: str = "max-return"
    """How `normalise` turns returns into scores (`reports.normalisation.NORMALISATIONS`)."""
    metric: str = "auto"
    """What `info` reports as each task's metric: ``auto`` (the task's own), ``return`` or ``success`` (`METRICS`)."""

    @classmethod
    def from_runs(cls, runs: Iterable[RunRecord]) -> Catalog:
        cat = cls()
        seen: dict[tuple[str, str], dict[tuple[Any, ...], list[Path]]] = {}
        for r in sorted(runs, key=lambda r: str(r.path)):
            key = (r.suite, r.task)
            cat.tasks.setdefault(key, r.task_facts)
            seen.setdefault(key, {}).setdefault(_facts_key(r.task_facts), []).append(r.path)
            order = cat.suites.setdefault(r.suite, [])
            for t in [*(r.task_facts.get("suite_tasks") or ()), r.task]:
                if t not in order:
                    order.append(t)
            cat.methods.setdefault(r.method, r.method_facts)
        cat.conflicts = {k: v for k, v in seen.items() if len(v) > 1}
        return cat

    def info(self, suite: str, task: str) -> TaskInfo:
        """Metric, max_return and success bar of a task that has runs; other names fail listing the known ones."""
        try:
            f = self.tasks[(suite, task)]
        except KeyError:
            known = ", ".join(f"{s}/{t}" for s, t in self.tasks) or "(none)"
            raise KeyError(f"no task facts for {suite}/{task}: no run of it here; tasks with runs: {known}") from None
        metric = f["metric"] if self.metric == "auto" else cast(Literal["return", "success"], self.metric)  # METRICS
        return TaskInfo(metric=metric, max_return=f["max_return"], success_bar=f["success_bar"])

    def use_metric(self, metric: str) -> None:
        """Score every task on ``metric`` (`METRICS`); ``success`` on a task without a success flag fails naming it."""
        if metric not in METRICS:
            raise ValueError(f"unknown metric {metric!r}; valid: {', '.join(METRICS)}")
        if metric == "success":
            flagless = [f"{s}/{t}" for (s, t), f in sorted(self.tasks.items()) if f["metric"] != "success"]
            if flagless:
                one = len(flagless) == 1
                raise ValueError(f"metric 'success' needs a success flag, and {', '.join(flagless)} "
                                 f"{'has' if one else 'have'} none (meta.json records metric 'return'); "
                                 f"valid for {'it' if one else 'them'}: auto, return")
        self.metric = metric

    def normalise(self, value: float, suite: str, task: str) -> float:
        """``value`` (the task's metric) as a normalised score under this catalog's `normalisation`."""
        info = self.info(suite, task)
        random = random_return(suite, task) if self.normalisation == "random-success" and info["metric"] == "return" \
            else None
        return normalise(value, info["metric"], info["max_return"], info["success_bar"], self.normalisation, random)

    def title(self, suite: str, task: str) -> str:
        """The task's row title (``Sit_Simple``) as its runs recorded it; the name where none did."""
        return str(self.tasks.get((suite, task), {}).get("title") or task)

    def titles(self, suite: str, tasks: Iterable[str]) -> dict[str, str]:
        return {t: self.title(suite, t) for t in tasks}

    def suite_tasks(self, suite: str) -> list[str]:
        """Every task of the suite the runs know of, in canonical order."""
        return list(self.suites.get(suite, ()))

    def order_tasks(self, suite: str, tasks: Iterable[str]) -> list[str]:
        """Tasks in the suite's canonical order, unknown ones alphabetically after."""
        canon = self.suite_tasks(suite)
        tasks = set(tasks)
        return [t for t in canon if t in tasks] + sorted(tasks - set(canon))

    def groups(self, suite: str, tasks: Iterable[str]) -> list[list[str]] | None:
        """The tasks split by their recorded group (humanoid: dynamic, static), in canonical order; None without."""
        out: dict[str, list[str]] = {}
        for t in self.order_tasks(suite, tasks):
            group = self.tasks.get((suite, t), {}).get("group")
            if group:
                out.setdefault(str(group), []).append(t)
        return list(out.values()) or None

    def method_title(self, method: str) -> str:
        """The method's registered report title (``MVR``; ``TQC`` for task-only)."""
        return str(self.methods.get(method, {}).get("title") or method)

    def method_order(self, method: str) -> int:
        """The method's registration order (the column order); methods without it come last."""
        order = self.methods.get(method, {}).get("order")
        return 1 << 30 if order is None else int(order)
