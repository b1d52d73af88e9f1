"""The run checks behind ``harness report --check``: what makes a table cell untrustworthy, one line a problem.

A cell (suite, task, method[/variant]) must have enough distinct seeds, no repeated seed, one env version, budget,
step count, agent and backbone, only runs that finished (or reached ``at_step``), and no run whose VLM reward
never acted (summary.json's ``no_op``: a method that never filmed, fitted or changed the reward).
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable, Sequence
from pathlib import Path

from reports.catalog import Catalog
from reports.grouping import group_runs, label_key
from reports.load import RunRecord, load_runs


class ReportCheckError(ValueError):
    """``check`` found problems (too few seeds, mixed env versions or budgets, unfinished or no-op runs)."""

    def __init__(self, problems: Sequence[str]) -> None:
        self.problems = list(problems)
        super().__init__(f"report check failed with {len(self.problems)} problem(s):\n"
                         + "\n".join(f"  - {p}" for p in self.problems))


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
    did not finish (no ``summary.json``), did not reach ``at_step`` or records a no-op VLM reward. A suite
    whose cells each agree but differ from each other in env version or budget fails too. ``methods`` names columns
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
                                                        label_key(k[1], catalog))):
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
            no_ops = [r for r in group if r.no_op]
            if no_ops:
                reasons: dict[str, list[str]] = defaultdict(list)
                for r in no_ops:
                    reasons[r.no_op or ""].append(str(r.seed))
                why = "; ".join(f"seed{'s' if len(seeds) > 1 else ''} {', '.join(seeds)}: {reason}"
                                for reason, seeds in reasons.items())
                problems.append(f"{name}: the VLM reward never acted in {len(no_ops)} of {len(group)} run(s) ({why})")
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
