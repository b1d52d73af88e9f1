"""``harness report --wandb``: a report's figures and tables as one W&B run (job type ``report``).

The run holds the report's options as its config, every PNG figure as an image (``figures/<name>``), every CSV table
as a W&B table (``tables/<name>``) and the Markdown report as HTML, so the figures sit beside the training runs that
``log.wandb`` logs. wandb is imported only here, when asked for; offline mode (the default) writes under
``<out>/wandb`` for a later ``wandb sync``.
"""

from __future__ import annotations

import csv
import html
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from runtime.wandb_log import WANDB_PIP

WANDB_MODES = ("offline", "online")


class ReportWandbError(ValueError):
    """``--wandb`` cannot log: wandb missing, or W&B refused the run (one line, with the fix)."""


def _number(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def typed_rows(rows: list[list[str]]) -> list[list[Any]]:
    """A CSV table's rows with one type per column, as W&B tables need: numbers where every non-empty cell of the
    column reads as one (W&B plots them), else text; an empty cell is None."""
    width = max((len(r) for r in rows), default=0)
    rows = [r + [""] * (width - len(r)) for r in rows]
    numeric = [all(r[j] == "" or _number(r[j]) is not None for r in rows) for j in range(width)]
    return [[None if c == "" else (_number(c) if numeric[j] else c) for j, c in enumerate(r)] for r in rows]


def log_report(paths: Sequence[Path], markdown: str, out: Path, *, config: dict[str, Any], project: str,
               mode: str = "offline", entity: str | None = None, group: str | None = None) -> str:
    """Log a written report (``paths``: its files; ``markdown``: report.md's text) to a new W&B run under
    ``out``; returns the run's folder (offline) or URL (online)."""
    try:
        import wandb
    except ImportError:
        raise ReportWandbError(f"--wandb needs the wandb package, which is not installed: {WANDB_PIP}") from None
    if mode not in WANDB_MODES:
        raise ReportWandbError(f"--wandb-mode {mode!r} is not a mode; valid: {', '.join(WANDB_MODES)}")
    try:
        run = wandb.init(project=project, entity=entity or None, group=group or None, job_type="report",
                         name=f"report {Path(config.get('runs_dir', out)).name}", dir=str(out),
                         mode="offline" if mode == "offline" else "online",
                         config=config, reinit="finish_previous", settings=wandb.Settings(console="off",
                                                                                          disable_git=True))
    except wandb.errors.Error as err:
        raise ReportWandbError(f"W&B could not start a run in {mode} mode ({err}); run `wandb login`, or use "
                               "--wandb-mode offline and `wandb sync` later") from None
    data: dict[str, Any] = {}
    for path in paths:
        if path.suffix == ".png":
            data[f"figures/{path.stem}"] = wandb.Image(str(path))
        elif path.suffix == ".csv":
            with open(path, newline="") as f:
                rows = list(csv.reader(f))
            if rows:
                data[f"tables/{path.stem}"] = wandb.Table(columns=[*rows[0]], data=typed_rows(rows[1:]))
    data["report"] = wandb.Html(f"<pre>{html.escape(markdown)}</pre>")
    run.log(data)
    where = str(Path(run.dir).parent) if mode == "offline" else str(run.url)
    run.finish()
    return where
