"""Per-task result tables (mean ± std, success-bar mark, best in bold, average rank) in Markdown, LaTeX and CSV.

The rules reproduce the paper's Tables 1 and 2: a cell is the mean ± std over seeds of the final score;
the best mean of a task is bold among the ranked columns (every tied entry; none when the best is 0,
as in the paper's pixel table); ``\\cmark`` marks a mean that reaches the task's success bar; the
average rank of a column is the mean over tasks of the rank of its mean, with tied means sharing the
best rank ("min" ties, which is how the paper's Table 2 ranks 1.50, 2.20, 2.40, 2.00, 3.90 come out).
Ties and bold are judged on the printed (rounded) means, so they agree with what the reader sees.
A cell with fewer seeds than its table asks for carries `SEEDS_MARK`, one holding runs whose VLM reward never
acted `NO_OP_MARK`; the table's ``mark_notes`` explain each (`reports.marks` sets both).
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from core.stats import Ties, average_ranks, rank_rows
from reports.tabular import SimpleTable, latex_float, latex_tabular, markdown_table, md_escape, tex_escape

CHECK_MD = "✓"
CHECK_TEX = r"\cmark"
SEEDS_MARK = "‡"
"""Marks a cell with fewer seeds than asked (a double dagger: references' † already means 'not comparable')."""
NO_OP_MARK = "§"
"""Marks a cell holding runs whose VLM reward never acted (summary.json's no_op)."""
_TEX_MARKS = {SEEDS_MARK: r"\ddagger", NO_OP_MARK: r"\S"}
LATEX_PREAMBLE = r"% needs \usepackage{booktabs,pifont} and \newcommand{\cmark}{\ding{51}} (as the paper)"


@dataclass
class Column:
    """One column of a result table: our method (``source`` None) or a published reference."""

    key: str
    title: str
    method: str | None = None
    variant: str | None = None
    ranked: bool = True
    """Whether the column takes part in bold and ranks (references placed beside ours do not)."""
    source: str | None = None
    """Reference table id for published numbers, None for our runs."""
    note: str | None = None


@dataclass
class Cell:
    """Mean ± std of one (task, column), with the precision it is printed at and its marks."""

    mean: float
    std: float | None = None
    n: int | None = None
    seeds: tuple[int, ...] = ()
    step: int | None = None
    mean_decimals: int = 2
    std_decimals: int = 2
    bold: bool = False
    mark: bool = False
    """True when the mean reaches the task's success bar (shown as a check mark)."""
    seeds_expected: int | None = None
    """Seeds the cell's table asks for (min_seeds, else the most any of its cells has); None: not counted."""
    no_ops: int = 0
    """How many of the cell's runs record that their VLM reward never acted (summary.json's no_op)."""
    no_op_reason: str = ""

    @property
    def n_seeds(self) -> int:
        """Distinct seeds behind the mean."""
        return len(set(self.seeds)) if self.seeds else (self.n or 0)

    @property
    def few_seeds(self) -> bool:
        """True when the cell has fewer seeds than its table asks for."""
        return self.seeds_expected is not None and self.n_seeds < self.seeds_expected

    @property
    def flags(self) -> str:
        """The cell's footnote markers: `SEEDS_MARK` (too few seeds), `NO_OP_MARK` (no-op runs); '' for neither."""
        return (SEEDS_MARK if self.few_seeds else "") + (NO_OP_MARK if self.no_ops else "")

    @property
    def shown(self) -> float:
        """The mean as printed; ties and bold are judged on it."""
        return round(self.mean, self.mean_decimals)

    def text(self, sep: str = " ± ") -> str:
        mean = f"{self.mean:.{self.mean_decimals}f}"
        return mean if self.std is None else f"{mean}{sep}{self.std:.{self.std_decimals}f}"


@dataclass
class ResultTable:
    """Tasks × columns of cells plus what the renderers need (bars, groups, ranks, notes)."""

    name: str
    suite: str
    metric: str
    tasks: list[str]
    columns: list[Column]
    cells: dict[tuple[str, str], Cell]
    success_bars: dict[str, float | None] = field(default_factory=dict)
    max_returns: dict[str, float | None] = field(default_factory=dict)
    groups: list[list[str]] | None = None
    titles: dict[str, str] = field(default_factory=dict)
    """Row title per task (``sit_simple`` -> ``Sit_Simple``); a task without one is shown by its name."""
    caption: str = ""
    label: str = ""
    notes: list[str] = field(default_factory=list)
    mark_notes: list[str] = field(default_factory=list)
    """Legend lines of the cells' markers: after the notes in Markdown, under the bottom rule in LaTeX."""
    summary_rows: list[tuple[str, dict[str, Cell]]] = field(default_factory=list)
    """Rows after the tasks such as a printed 'Average' (reference tables)."""
    show_marks: bool = True
    show_rank: bool = True
    show_bold: bool = True
    ties: Ties = "min"
    ranks: dict[str, float] = field(default_factory=dict)
    task_ranks: dict[tuple[str, str], float] = field(default_factory=dict)

    def task_title(self, task: str) -> str:
        """The row title of a task: its recorded title (from the runs' meta.json or the reference), else its name."""
        return self.titles.get(task) or task

    @property
    def ranked_columns(self) -> list[Column]:
        return [c for c in self.columns if c.ranked]

    @property
    def show_bar_column(self) -> bool:
        """The paper's 'Success / Max Return' column: return tasks that have a bar or a maximum."""
        return self.metric == "return" and any(
            self.success_bars.get(t) is not None or self.max_returns.get(t) is not None for t in self.tasks)


def _bold_cells(cells: Sequence[Cell]) -> None:
    if not cells:
        return
    best = max(c.shown for c in cells)
    if best == 0:
        return  # nothing achieved anything: the paper leaves such rows without bold
    for c in cells:
        c.bold = c.shown == best


def finalize(table: ResultTable) -> ResultTable:
    """Set bold, success marks and (average) ranks from the cells; returns the same table."""
    ranked = [c.key for c in table.ranked_columns]
    for cell in table.cells.values():
        cell.bold = False
        cell.mark = False
    for task in table.tasks:
        bar = table.success_bars.get(task)
        for col in table.columns:
            found = table.cells.get((task, col.key))
            if found is not None and table.show_marks and bar is not None:
                found.mark = found.mean >= bar
        if table.show_bold:
            _bold_cells([table.cells[(task, k)] for k in ranked if (task, k) in table.cells])
    for _, row in table.summary_rows:
        for cell in row.values():
            cell.bold = False
        if table.show_bold:
            _bold_cells([row[k] for k in ranked if k in row])
    table.ranks, table.task_ranks = {}, {}
    if ranked and table.tasks:
        values = np.array([[table.cells[(t, k)].shown if (t, k) in table.cells else np.nan for k in ranked]
                           for t in table.tasks])
        per_task = rank_rows(values, ties=table.ties)
        for i, t in enumerate(table.tasks):
            for j, k in enumerate(ranked):
                if not math.isnan(per_task[i, j]):
                    table.task_ranks[(t, k)] = float(per_task[i, j])
        for k, r in zip(ranked, average_ranks(values, ties=table.ties), strict=True):
            if not math.isnan(r):
                table.ranks[k] = float(r)
    return table


def best_ranks(table: ResultTable) -> set[str]:
    """Columns whose printed average rank is the lowest (bold in the rank row)."""
    if not table.ranks:
        return set()
    best = min(round(r, 2) for r in table.ranks.values())
    return {k for k, r in table.ranks.items() if round(r, 2) == best}


def _fmt_number(x: float | None) -> str:
    if x is None:
        return "?"
    return str(int(x)) if float(x).is_integer() else f"{x:g}"


def _bar_text(table: ResultTable, task: str) -> str:
    return f"{_fmt_number(table.success_bars.get(task))} / {_fmt_number(table.max_returns.get(task))}"


# ---------------------------------------------------------------- Markdown

def _md_cell(cell: Cell | None) -> str:
    if cell is None:
        return "—"
    text = cell.text()
    if cell.bold:
        text = f"**{text}**"
    if cell.mark:
        text += f" {CHECK_MD}"
    if cell.flags:
        text += f" {cell.flags}"
    return text


def to_markdown(table: ResultTable) -> str:
    """The table as GitHub Markdown, with its notes (legend, references, caveats) below."""
    header = ["Task"] + [md_escape(c.title) for c in table.columns]
    if table.show_bar_column:
        header.append("Success / Max Return")
    rows = []
    for task in table.tasks:
        row = [table.task_title(task)] + [_md_cell(table.cells.get((task, c.key))) for c in table.columns]
        if table.show_bar_column:
            row.append(_bar_text(table, task))
        rows.append(row)
    for title, cells in table.summary_rows:
        row = [title] + [_md_cell(cells.get(c.key)) for c in table.columns]
        if table.show_bar_column:
            row.append("—")
        rows.append(row)
    if table.show_rank and table.ranks:
        best = best_ranks(table)
        row = ["Average rank"]
        for c in table.columns:
            r = table.ranks.get(c.key)
            row.append("—" if r is None else (f"**{r:.2f}**" if c.key in best else f"{r:.2f}"))
        if table.show_bar_column:
            row.append("—")
        rows.append(row)
    return markdown_table(header, rows, table.notes + table.mark_notes)


# ---------------------------------------------------------------- LaTeX

def _tex_cell(cell: Cell | None) -> str:
    if cell is None:
        return r"\textemdash"
    body = cell.text(sep=r" \pm ")
    math = f"\\mathbf{{{body}}}" if cell.bold else body
    marks = "".join(_TEX_MARKS[m] for m in cell.flags)
    text = f"${math}^{{{marks}}}$" if marks else f"${math}$"
    if cell.mark:
        text += f"~{CHECK_TEX}"
    return text


def to_latex(table: ResultTable, caption: str | None = None, label: str | None = None) -> str:
    """A booktabs tabular as in the paper (``\\mathbf`` best, ``~\\cmark``, rank row); with a caption, a table float.

    Task groups (dynamic, static) are blocks between ``\\midrule`` lines, then the summary rows, then the rank row."""
    header = ["Task"] + [tex_escape(c.title) for c in table.columns]
    if table.show_bar_column:
        header.append("Success / Max Return")
    groups = [list(g) for g in (table.groups or []) if any(t in table.tasks for t in g)]
    grouped = {t for g in groups for t in g}
    tasks = [[t for t in g if t in table.tasks] for g in groups]
    rest = [t for t in table.tasks if t not in grouped]
    if rest:
        tasks.append(rest)
    blocks: list[list[list[str]]] = []
    for block in tasks:
        rows = []
        for task in block:
            row = [tex_escape(table.task_title(task))]
            row += [_tex_cell(table.cells.get((task, c.key))) for c in table.columns]
            if table.show_bar_column:
                row.append(_bar_text(table, task))
            rows.append(row)
        blocks.append(rows)
    if not blocks:
        blocks.append([])  # no task rows: the summary and rank rows still follow a \midrule of their own
    if table.summary_rows:
        rows = []
        for title, cells in table.summary_rows:
            row = [tex_escape(title)] + [_tex_cell(cells.get(c.key)) for c in table.columns]
            if table.show_bar_column:
                row.append(r"\textemdash")
            rows.append(row)
        blocks.append(rows)
    if table.show_rank and table.ranks:
        best = best_ranks(table)
        row = ["Average Rank"]
        for c in table.columns:
            r = table.ranks.get(c.key)
            row.append(r"\textemdash" if r is None else (f"\\textbf{{{r:.2f}}}" if c.key in best else f"{r:.2f}"))
        if table.show_bar_column:
            row.append(r"\textemdash")
        blocks.append([row])
    body = latex_tabular(header, *blocks, footer=[tex_escape(n) for n in table.mark_notes])
    caption = table.caption if caption is None else caption
    label = table.label if label is None else label
    if caption:
        body = latex_float(body, tex_escape(caption), label)
    return LATEX_PREAMBLE + "\n" + body + "\n"


# ---------------------------------------------------------------- CSV

CSV_COLUMNS = ("row", "suite", "task", "column", "title", "source", "method", "variant", "mean", "std", "n",
               "seeds", "step", "bold", "reaches_bar", "rank", "metric", "n_seeds", "n_seeds_expected", "fewer_seeds",
               "no_op_runs", "no_op_reason")


def to_csv(table: ResultTable) -> str:
    """Long CSV: one line per (task, column) with mean, std, n, seeds, bold, bar, rank, the metric, our cells' seed
    count against the count asked for and their no-op runs; then summary and rank lines."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    cols = {c.key: c for c in table.columns}
    for task in table.tasks:
        for c in table.columns:
            cell = table.cells.get((task, c.key))
            if cell is None:
                continue
            rank = table.task_ranks.get((task, c.key))
            w.writerow(["task", table.suite, task, c.key, c.title, c.source or "", c.method or "", c.variant or "",
                        repr(cell.mean), "" if cell.std is None else repr(cell.std), cell.n or "",
                        " ".join(map(str, cell.seeds)), cell.step or "", int(cell.bold), int(cell.mark),
                        "" if rank is None else rank, table.metric, "" if c.source else cell.n_seeds,
                        cell.seeds_expected or "", int(cell.few_seeds), cell.no_ops, cell.no_op_reason])
    for title, cells in table.summary_rows:
        for k, cell in cells.items():
            c = cols[k]
            w.writerow(["summary", table.suite, title, k, c.title, c.source or "", c.method or "", c.variant or "",
                        repr(cell.mean), "" if cell.std is None else repr(cell.std), cell.n or "", "", "",
                        int(cell.bold), "", "", table.metric, "", "", "", "", ""])
    for k, r in table.ranks.items():
        c = cols[k]
        w.writerow(["average_rank", table.suite, "", k, c.title, c.source or "", c.method or "", c.variant or "",
                    repr(r), "", "", "", "", int(k in best_ranks(table)), "", "", table.metric, "", "", "", "", ""])
    return buf.getvalue()


def render(table: ResultTable | SimpleTable, fmt: str) -> str:
    """Render a table as ``md``, ``latex`` or ``csv``; other names fail with the valid choices."""
    if fmt in ("md", "markdown"):
        return table.to_markdown() if isinstance(table, SimpleTable) else to_markdown(table)
    if fmt in ("latex", "tex"):
        return table.to_latex() if isinstance(table, SimpleTable) else to_latex(table)
    if fmt == "csv":
        return table.to_csv() if isinstance(table, SimpleTable) else to_csv(table)
    raise ValueError(f"unknown table format {fmt!r}; valid: md, latex, csv")


def copy_table(table: ResultTable) -> ResultTable:
    """A copy whose cells and lists can be changed without touching the original."""
    return replace(
        table,
        tasks=list(table.tasks), columns=[replace(c) for c in table.columns],
        cells={k: replace(v) for k, v in table.cells.items()},
        success_bars=dict(table.success_bars), max_returns=dict(table.max_returns), titles=dict(table.titles),
        notes=list(table.notes), mark_notes=list(table.mark_notes),
        summary_rows=[(t, {k: replace(v) for k, v in r.items()}) for t, r in table.summary_rows],
        ranks=dict(table.ranks), task_ranks=dict(table.task_ranks),
    )
