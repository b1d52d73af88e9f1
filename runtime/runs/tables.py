"""The run's CSV tables (eval.csv, updates.csv): formatting and reading with one-line errors."""

from __future__ import annotations

from pathlib import Path

from core import run_format
from runtime.runs.errors import RunDirError


def _rows_text(n: int) -> str:
    return f"{n} row" if n == 1 else f"{n} rows"


def _fmt(v: float | None) -> str:
    if v is None:
        return ""
    if float(v).is_integer() and abs(v) < 1e15:
        return str(int(v))
    return f"{v:.6g}"


def read_table(path: Path) -> list[dict[str, float]]:
    """The rows of a results table (`core.run_format.read_table`); a damaged line is a one-line RunDirError."""
    try:
        return run_format.read_table(path)
    except run_format.TableError as err:
        raise RunDirError(str(err)) from None
