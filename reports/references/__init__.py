"""Published reference numbers (the MVR paper's tables, TD-MPC2, HumanoidBench, SimbaV2) and placing them beside ours.

Each ``*.json`` file here is one transcribed table with its source, environment version and whether it is
strictly comparable with our runs. Cells keep the printed text (``"576.59 ± 371.0"``) so the precision of
the source survives; the loader turns them into floats plus decimals. Rows are always tasks (our task
names), columns methods, whatever the source's orientation (``transposed_in_source`` says so). A table
carries the task facts its own rendering needs: a row's ``title`` (``Sit_Simple``), ``success_bar`` and
``max_return`` where the source prints them, and ``groups`` (task lists ruled apart in LaTeX, as Table 1's
dynamic and static tasks); nothing here asks the ``tasks`` package.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from dataclasses import replace as _replace
from functools import cache
from pathlib import Path
from typing import Any

from reports.tables import Cell, Column, ResultTable, copy_table, finalize

REFERENCE_DIR = Path(__file__).parent

REFERENCE_SETS: dict[str, tuple[str, ...]] = {
    "paper": ("paper-table1", "paper-table2"),
    "paper-appendix": (
        "paper-views", "paper-vlm-size", "paper-algorithms", "paper-simba", "paper-backbones", "paper-pole",
        "paper-hand-camera", "paper-furl-metaworld", "paper-furl-humanoid", "paper-roboclip-original",
        "paper-pixel", "paper-sparse", "paper-rvlm-only", "paper-attention-pooling", "paper-all-views",
    ),
    "tdmpc2": ("tdmpc2-cw10",),
    "humanoidbench": ("humanoidbench-h1hand", "humanoidbench-hand-ablation"),
    "simbav2": ("simbav2-h1",),
}
REFERENCE_SETS["published"] = REFERENCE_SETS["tdmpc2"] + REFERENCE_SETS["humanoidbench"] + REFERENCE_SETS["simbav2"]
REFERENCE_SETS["all"] = REFERENCE_SETS["paper"] + REFERENCE_SETS["paper-appendix"] + REFERENCE_SETS["published"]
"""Names accepted by ``--with-references`` (also any single reference id, or a comma-separated list)."""

TAGS = {"tdmpc2": "TD-MPC2", "humanoidbench": "HumanoidBench", "simbav2": "SimbaV2"}
"""Short source tag shown after a reference column's title, by id prefix (paper tables: ``paper T1`` ...)."""

_NUMBER = re.compile(r"^\s*(-?\d+(?:\.(\d+))?)\s*$")


@dataclass(frozen=True)
class RefColumn:
    """A column of a reference table and what it corresponds to in our runs."""

    key: str
    title: str
    method: str | None
    variant: str | None
    agent: str | None
    backbone: str | None
    step: int | None
    note: str | None
    comparable: bool


@dataclass
class ReferenceTable:
    """One transcribed table: provenance, columns, per-task cells (None where the source has none)."""

    id: str
    title: str
    source: str
    env_version: str
    suite: str
    metric: str
    steps: int | None
    seeds: int | None
    statistic: str
    comparable: bool
    notes: list[str]
    bold_best: bool
    marks: bool
    rank: bool
    columns: list[RefColumn]
    rows: dict[str, list[Cell | None]]
    row_facts: dict[str, dict[str, float | None]]
    titles: dict[str, str] = field(default_factory=dict)
    """Row title per task as the source prints it (``Sit_Simple``); tasks without one show their name."""
    groups: list[list[str]] | None = None
    """Task groups ruled apart in LaTeX (Table 1: dynamic, static), or None."""
    summary_rows: list[tuple[str, list[Cell | None]]] = field(default_factory=list)
    printed_average_rank: list[str] | None = None
    tex_label: str | None = None
    transposed_in_source: bool = False
    extras: dict[tuple[str, str], dict[str, Any]] = field(default_factory=dict)
    """Per (task, column) details from the source: per-seed values, intervals, notes."""

    @property
    def tag(self) -> str:
        """Short source shown after a placed column's title: ``paper T1``, ``paper sparse``, ``TD-MPC2`` ..."""
        prefix, _, rest = self.id.partition("-")
        if prefix == "paper":
            return "paper " + (rest.replace("table", "T") if rest.startswith("table") else rest)
        return TAGS.get(prefix, self.id)

    @property
    def tasks(self) -> list[str]:
        return list(self.rows)


def _parse_number(text: str, where: str) -> tuple[float, int]:
    m = _NUMBER.match(text)
    if not m:
        raise ValueError(f"{where}: cannot read number {text!r}")
    return float(m.group(1)), len(m.group(2) or "")


def parse_cell(raw: Any, where: str = "cell") -> tuple[Cell | None, dict[str, Any]]:
    """A printed cell (``"a ± b"``, ``"a"``, null, or ``{"value": ..., "seeds": [...], ...}``) as a Cell + extras."""
    if raw is None:
        return None, {}
    extras: dict[str, Any] = {}
    if isinstance(raw, dict):
        extras = {k: v for k, v in raw.items() if k != "value"}
        raw = raw["value"]
    if not isinstance(raw, str):
        raise ValueError(f"{where}: cells are printed strings like '1.00 ± 0.00', got {raw!r}")
    parts = raw.split("±")
    if len(parts) > 2:
        raise ValueError(f"{where}: more than one ± in {raw!r}")
    mean, md = _parse_number(parts[0], where)
    std, sd = _parse_number(parts[1], where) if len(parts) == 2 else (None, 2)
    seeds = extras.get("seeds")
    n = extras.get("n", len(seeds) if seeds else None)
    return Cell(mean=mean, std=std, n=n, mean_decimals=md, std_decimals=sd), extras


def _read(path: Path) -> ReferenceTable:
    d = json.loads(path.read_text(encoding="utf-8"))
    where = path.name
    columns = [RefColumn(
        key=c["key"], title=c["title"], method=c.get("method"), variant=c.get("variant"), agent=c.get("agent"),
        backbone=c.get("backbone"), step=c.get("step"), note=c.get("note"),
        comparable=bool(c.get("comparable", d["comparable"])),
    ) for c in d["columns"]]
    rows: dict[str, list[Cell | None]] = {}
    facts: dict[str, dict[str, float | None]] = {}
    titles: dict[str, str] = {}
    extras: dict[tuple[str, str], dict[str, Any]] = {}
    for r in d["rows"]:
        task = r["task"]
        if len(r["cells"]) != len(columns):
            raise ValueError(f"{where}: row {task!r} has {len(r['cells'])} cells for {len(columns)} columns")
        cells = []
        for col, raw in zip(columns, r["cells"], strict=True):
            cell, extra = parse_cell(raw, f"{where} {task}/{col.key}")
            cells.append(cell)
            if extra:
                extras[(task, col.key)] = extra
        rows[task] = cells
        facts[task] = {"success_bar": r.get("success_bar"), "max_return": r.get("max_return")}
        if r.get("title"):
            titles[task] = str(r["title"])
    summary = [(s["title"], [parse_cell(raw, f"{where} {s['title']}")[0] for raw in s["cells"]])
               for s in d.get("summary_rows", [])]
    return ReferenceTable(
        id=d["id"], title=d["title"], source=d["source"], env_version=d["env_version"], suite=d["suite"],
        metric=d["metric"], steps=d.get("steps"), seeds=d.get("seeds"), statistic=d["statistic"],
        comparable=bool(d["comparable"]), notes=list(d.get("notes", [])), bold_best=bool(d["bold_best"]),
        marks=bool(d["marks"]), rank=bool(d["rank"]), columns=columns, rows=rows, row_facts=facts, titles=titles,
        groups=[list(g) for g in d["groups"]] if d.get("groups") else None,
        summary_rows=summary, printed_average_rank=d.get("printed_average_rank"), tex_label=d.get("tex_label"),
        transposed_in_source=bool(d.get("transposed_in_source", False)), extras=extras,
    )


def reference_ids() -> list[str]:
    """Ids of all reference tables stored here."""
    return sorted(p.stem for p in REFERENCE_DIR.glob("*.json"))


@cache
def load_reference(ref_id: str) -> ReferenceTable:
    """One reference table by id; unknown ids fail with the list of valid ones."""
    path = REFERENCE_DIR / f"{ref_id}.json"
    if not path.is_file():
        raise KeyError(f"unknown reference table {ref_id!r}; valid: {', '.join(reference_ids())}")
    return _read(path)


def resolve_reference_names(names: str) -> list[str]:
    """Reference ids for ``--with-references`` (set names, ids, comma-separated), in order, without repeats."""
    ids: list[str] = []
    valid = sorted(REFERENCE_SETS) + reference_ids()
    for name in (n.strip() for n in names.split(",")):
        if not name:
            continue
        if name in REFERENCE_SETS:
            found = list(REFERENCE_SETS[name])
        elif name in reference_ids():
            found = [name]
        else:
            raise ValueError(f"unknown reference set {name!r}; valid: {', '.join(valid)}")
        ids += [i for i in found if i not in ids]
    if not ids:
        raise ValueError(f"no reference set named in {names!r}; valid: {', '.join(valid)}")
    return ids


def reference_table(ref: ReferenceTable | str) -> ResultTable:
    """A reference as a finalised ResultTable (bold, marks and ranks by the same rules as ours)."""
    ref = load_reference(ref) if isinstance(ref, str) else ref
    columns = [Column(key=c.key, title=c.title, method=c.method, variant=c.variant, source=ref.id, note=c.note)
               for c in ref.columns]
    cells = {(t, c.key): _replace(cell) for t, row in ref.rows.items()
             for c, cell in zip(ref.columns, row, strict=True) if cell is not None}
    tasks = ref.tasks
    groups = [list(g) for g in ref.groups] if ref.groups else None
    summary = [(title, {c.key: _replace(cell) for c, cell in zip(ref.columns, row, strict=True) if cell is not None})
               for title, row in ref.summary_rows]
    notes = [f"Source: {ref.source}.", f"Environment: {ref.env_version}.", f"Statistic: {ref.statistic}."]
    notes += ref.notes
    table = ResultTable(
        name=ref.id, suite=ref.suite, metric=ref.metric, tasks=tasks, columns=columns, cells=cells,
        success_bars={t: f["success_bar"] for t, f in ref.row_facts.items()},
        max_returns={t: f["max_return"] for t, f in ref.row_facts.items()},
        groups=groups, titles=dict(ref.titles), caption=ref.title, notes=notes, summary_rows=summary,
        show_marks=ref.marks, show_rank=ref.rank, show_bold=ref.bold_best,
    )
    return finalize(table)


def place_references(table: ResultTable, names: str) -> ResultTable:
    """A copy of ``table`` with the named references' columns beside ours, for our tasks of the same suite.

    Reference columns take no part in bold or ranks; columns that are not strictly comparable carry a †.
    """
    out = copy_table(table)
    for ref_id in resolve_reference_names(names):
        ref = load_reference(ref_id)
        if ref.suite != table.suite or ref.metric != table.metric:
            continue
        shared = [t for t in table.tasks if t in ref.rows]
        if not shared:
            continue
        for j, col in enumerate(ref.columns):
            if all(ref.rows[t][j] is None for t in shared):
                continue
            key = f"{ref.id}:{col.key}"
            title = f"{col.title} [{ref.tag}]" + ("" if col.comparable else "†")
            out.columns.append(Column(key=key, title=title, method=col.method, variant=col.variant,
                                      ranked=False, source=ref.id, note=col.note))
            for t in shared:
                cell = ref.rows[t][j]
                if cell is not None:
                    out.cells[(t, key)] = Cell(mean=cell.mean, std=cell.std, n=cell.n,
                                               mean_decimals=cell.mean_decimals, std_decimals=cell.std_decimals)
        comparable = "" if ref.comparable else " † not strictly comparable."
        out.notes.append(f"[{ref.tag}] {ref.title} ({ref.source}); environment: {ref.env_version}.{comparable}")
        out.notes += [f"[{ref.tag}] {c.title}: {c.note}." for c in ref.columns if c.note]
    return finalize(out)


__all__ = [
    "REFERENCE_SETS", "RefColumn", "ReferenceTable", "load_reference", "parse_cell", "place_references",
    "reference_ids", "reference_table", "resolve_reference_names",
]
