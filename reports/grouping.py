"""Runs grouped into table cells: the suite -> (task, column) grouping, column order and column titles.

A column is a method's label (``mvr``, or ``mvr/w-o-reg`` for a variant); its title comes from the method's
registered title and the runs' agent.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable, Sequence

from reports.catalog import Catalog
from reports.load import RunRecord, Score, run_score

DEFAULT_AGENT = "TQC"
"""The agent a method's title implies. Another agent is appended (``MVR-SAC``); a method whose registered title
is this agent alone (task-only: ``TQC``) takes the run's agent as its title (``SAC``)."""


def label_key(label: str, catalog: Catalog) -> tuple[int, str, str]:
    """Sort key of a column label: the method's registration order, its name, then the variant."""
    method, _, variant = label.partition("/")
    return catalog.method_order(method), method, variant


def order_labels(labels: Iterable[str], catalog: Catalog) -> list[str]:
    """Columns in the methods' registration order (recorded in meta.json), variants after their base."""
    return sorted(set(labels), key=lambda lab: label_key(lab, catalog))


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


def scored_runs(runs: Sequence[RunRecord], at_step: int | None) -> list[tuple[RunRecord, Score, int | None]]:
    """(run, its score, the score's step) for every run that has a score (at or before ``at_step`` if given)."""
    out = []
    for r in runs:
        s = run_score(r, at_step)
        if s is not None:
            out.append((r, s, s.step))
    return out
