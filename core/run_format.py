"""The run-directory format, in one place for the runtime that writes it and the reports that read it.

``<out>/<suite>/<task>/<method>[/<column>]/seed<k>/`` holds `CONFIG_FILE`, `META_FILE` (schema `META_SCHEMA`,
with the task and method entries reports need: `META_TASK_KEYS`, `META_METHOD_KEYS`), `EVAL_FILE` (columns
`EVAL_COLUMNS` first), `UPDATES_FILE`, `SUMMARY_FILE` (only when complete), the checkpoint folders
(`CHECKPOINT_DIRS`, each holding the ``CHECKPOINT_*`` files; temp and set-aside ones by prefix), ``tb/``,
``recordings/`` and `LOCK_FILE`.
`read_table` is the one reader of the CSV tables.
"""

from __future__ import annotations

import csv
from pathlib import Path

CONFIG_FILE = "config.json"
"""The resolved run config (`runtime.config.to_dict`)."""
META_FILE = "meta.json"
"""Provenance (commit, versions, machine, command) and the task and method facts reports read."""
EVAL_FILE = "eval.csv"
"""One row per evaluation."""
UPDATES_FILE = "updates.csv"
"""One row per reward-model update."""
SUMMARY_FILE = "summary.json"
"""Written last: the run is complete."""
SUMMARY_NO_OP = "no_op"
"""`SUMMARY_FILE`'s key for a VLM method that never acted: a one-line reason (``"mvr never filmed an episode: ..."``)
when the run's reward method never filmed, never fitted or never changed the reward; absent or null otherwise."""
EVAL_COLUMNS = ("step", "return_mean", "return_std", "success_rate", "episodes")
"""The first columns of `EVAL_FILE`, in this order; the method's own statistics follow."""
META_SCHEMA = 2
"""Version of meta.json's layout: 2 holds the ``task`` and ``method`` entries reports read; a schema-1 file lacks
them (``python -m harness.migrate`` adds them)."""
META_TASK_KEYS = ("suite", "name", "metric", "max_return", "success_bar")
"""The ``task`` entry keys every report needs."""
META_METHOD_KEYS = ("name", "title", "order", "column")
"""The ``method`` entry keys every report needs."""

CHECKPOINT_DIRS = ("checkpoint", "checkpoint.prev")
"""The two newest complete checkpoints, newest first: a damaged newest one falls back to the previous one."""
CHECKPOINT_AGENT = "agent.bin"
"""In a checkpoint folder: the agent's parameters, optimiser states and entropy coefficient (no pickle)."""
CHECKPOINT_BUFFER = "buffer.npz"
"""The replay buffer's arrays (when ``checkpoint.save_buffer``)."""
CHECKPOINT_ENVS = "envs.npz"
"""Each training env's action replay since its last reset (with state.json's RNG states: the envs again)."""
CHECKPOINT_METHOD = "method"
"""The reward method's state tree (``method.json`` + ``method.npz``, `core.state_io`)."""
CHECKPOINT_RELAY = "relay.bin"
"""The relay agent of a method that trains a second policy (FuRL)."""
CHECKPOINT_STATE = "state.json"
"""Written last into a checkpoint: the loop counters, every RNG, file digests; a folder with it is complete."""
TMP_PREFIX = ".checkpoint-"
"""A checkpoint being written (`CheckpointWriter`); one holding its state.json is complete, and a candidate."""
DAMAGED_PREFIX = "checkpoint.damaged-"
"""A damaged checkpoint set aside (``checkpoint.damaged-1/``, ...): kept for inspection, never read or deleted."""
TRASH_PREFIX = ".deleting-"
"""A superseded checkpoint renamed out of the way before it is deleted (a kill mid-delete leaves no half copy)."""
LOCK_FILE = ".lock"
"""In every run directory a process trained in: flock'ed while it trains, holding ``<pid> <host>``; emptied when the
lock is released (the file stays; a killed process leaves its line but no flock, which reads as free)."""


class TableError(ValueError):
    """A results table that cannot be read as one: the message names the file, the line and what to do."""


def read_table(path: Path) -> list[dict[str, float]]:
    """The rows of a results table (eval.csv, updates.csv); a line that is not a row of numbers under the header
    (garbage, a truncated line, an edit) is a one-line TableError naming the file and the line."""
    if not path.is_file():
        return []
    fix = "restore it, or rerun with --force to start the run over"
    try:
        lines = path.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as err:
        raise TableError(f"{path} is unreadable ({type(err).__name__}: {err}); {fix}") from None
    rows: list[dict[str, float]] = []
    header: list[str] | None = None
    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            fields = next(csv.reader([line]), [])
        except csv.Error as err:
            raise TableError(f"{path}, line {n}: not a CSV row ({err}); {fix}") from None
        if header is None:
            if fields[:1] != ["step"]:
                raise TableError(f"{path}, line 1: {line[:60]!r} is not the table's header (step, ...); {fix}")
            header = fields
            continue
        if len(fields) != len(header):
            raise TableError(f"{path}, line {n}: {len(fields)} fields where the header has {len(header)} "
                              f"(truncated or edited?); {fix}")
        row = {}
        for k, v in zip(header, fields, strict=True):
            if v == "":
                continue
            try:
                row[k] = float(v)
            except ValueError:
                raise TableError(f"{path}, line {n}: {k} = {v[:40]!r} is not a number; {fix}") from None
        if "step" not in row:
            raise TableError(f"{path}, line {n}: the row has no step; {fix}")
        rows.append(row)
    return rows
