"""Footnote marks of report cells: fewer seeds than asked (`SEEDS_MARK`) and runs whose VLM reward never acted
(`NO_OP_MARK`), with the legend lines that explain them, so early or broken runs show in every output.

"Asked" is ``min_seeds`` when given, else the most seeds any cell of the same table (or figure) has: a cell with
fewer seeds than its peers is marked even without ``--check`` (which still fails on it only with ``--min-seeds``).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

from reports.load import RunRecord
from reports.tables import NO_OP_MARK, SEEDS_MARK, ResultTable


@dataclass(frozen=True)
class Entry:
    """One marked cell (or curve) as its legend line names it."""

    name: str
    seeds: int
    runs: int
    no_ops: int
    reason: str


def expected_seeds(counts: Iterable[int], min_seeds: int | None) -> int | None:
    """The seeds asked of each cell: ``min_seeds`` when given, else the largest of ``counts`` (None: no cells)."""
    if min_seeds is not None:
        return min_seeds
    return max(counts, default=None)


def no_op_summary(runs: Sequence[RunRecord]) -> tuple[int, str]:
    """How many of ``runs`` record that their VLM reward never acted, and their distinct reasons ('' for none)."""
    reasons = [r.no_op for r in runs if r.no_op]
    return len(reasons), "; ".join(dict.fromkeys(reasons))


def entry(name: str, runs: Sequence[RunRecord], seeds: int | None = None) -> Entry:
    """The `Entry` of a cell named ``name`` holding ``runs`` (``seeds``: its distinct seeds, by default counted)."""
    count, reason = no_op_summary(runs)
    return Entry(name, len({r.seed for r in runs}) if seeds is None else seeds, len(runs), count, reason)


def legend(entries: Sequence[Entry], expected: int | None, min_seeds: int | None) -> list[str]:
    """The legend lines of the marked ones among ``entries``: '‡ n of N seeds: ...' and '§ VLM reward never ...'."""
    lines = []
    short: dict[int, list[str]] = {}
    for e in entries:
        if expected is not None and e.seeds < expected:
            short.setdefault(e.seeds, []).append(e.name)
    if short:
        asked = "asked for" if min_seeds is not None else "the most seeds a cell here has"
        groups = "; ".join(f"{n} of {expected} seeds: {', '.join(names)}" for n, names in sorted(short.items()))
        lines.append(f"{SEEDS_MARK} {groups} ({expected}: {asked}).")
    acted = [f"{e.no_ops} of {e.runs} runs of {e.name} ({e.reason})" for e in entries if e.no_ops]
    if acted:
        lines.append(f"{NO_OP_MARK} VLM reward never acted in {'; '.join(acted)}.")
    return lines


def flags(e: Entry, expected: int | None) -> str:
    """The markers an entry carries: `SEEDS_MARK` with fewer than ``expected`` seeds, `NO_OP_MARK` with no-op runs."""
    return (SEEDS_MARK if expected is not None and e.seeds < expected else "") + (NO_OP_MARK if e.no_ops else "")


def mark_table(table: ResultTable, runs: Mapping[tuple[str, str], Sequence[RunRecord]],
               min_seeds: int | None) -> ResultTable:
    """Set each of our cells' expected seeds and no-op runs (``runs``: the runs behind each (task, column) cell)
    and the table's legend lines; returns the same table."""
    titles = {c.key: c.title for c in table.columns}
    keys = [(t, c.key) for t in table.tasks for c in table.columns if (t, c.key) in table.cells and (t, c.key) in runs]
    expected = expected_seeds((table.cells[k].n_seeds for k in keys), min_seeds)
    entries = []
    for task, key in keys:
        cell = table.cells[(task, key)]
        e = entry(f"{table.task_title(task)} / {titles[key]}", runs[(task, key)], cell.n_seeds)
        cell.seeds_expected, cell.no_ops, cell.no_op_reason = expected, e.no_ops, e.reason
        entries.append(e)
    table.mark_notes = legend(entries, expected, min_seeds)
    return table


def merge(*marks: str) -> str:
    """The markers found in any of ``marks``, each once, in the legend's order."""
    found = "".join(marks)
    return "".join(m for m in (SEEDS_MARK, NO_OP_MARK) if m in found)


def column_flags(table: ResultTable, key: str) -> str:
    """The markers any of column ``key``'s cells carries (for rows and legends that pool a column's cells)."""
    return merge(*(c.flags for (_, k), c in table.cells.items() if k == key))


def pooled_note(marks: str, where: str) -> str:
    """The legend line of numbers that pool marked cells (aggregates, ablation ratios): those are under ``where``."""
    return f"{marks}: a cell behind the number is marked so in {where}." if marks else ""
