"""A run directory and its files: config, meta, the results tables and what a resume checks them against."""

from __future__ import annotations

import csv
import io
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from core.run_format import (
    CHECKPOINT_DIRS,
    CHECKPOINT_STATE,
    CONFIG_FILE,
    EVAL_COLUMNS,
    EVAL_FILE,
    LOCK_FILE,
    META_FILE,
    META_SCHEMA,
    SUMMARY_FILE,
    TMP_PREFIX,
    UPDATES_FILE,
)
from runtime.config import RunConfig, to_dict
from runtime.runs.errors import RunDirError
from runtime.runs.identity import identity
from runtime.runs.io import atomic_write_json, atomic_write_text, read_json
from runtime.runs.provenance import run_meta
from runtime.runs.tables import _fmt, _rows_text, read_table

if TYPE_CHECKING:
    from tasks.base import TaskSpec

@dataclass
class RunDir:
    """A run directory and its files."""

    path: Path

    @property
    def config_path(self) -> Path:
        return self.path / CONFIG_FILE

    @property
    def checkpoint_path(self) -> Path:
        return self.path / CHECKPOINT_DIRS[0]

    @property
    def summary_path(self) -> Path:
        return self.path / SUMMARY_FILE

    @property
    def eval_path(self) -> Path:
        return self.path / EVAL_FILE

    def is_complete(self) -> bool:
        return self.summary_path.is_file() and bool(read_json(self.summary_path).get("complete"))

    def is_new(self) -> bool:
        """Whether the directory holds nothing of a run yet (missing, or only its lock file)."""
        return not self.path.is_dir() or all(p.name == LOCK_FILE for p in self.path.iterdir())

    def has_checkpoint(self) -> bool:
        """Whether a checkpoint folder (or a complete temp one, a swap cut short) holds a state.json (unverified)."""
        return any((self.path / name / CHECKPOINT_STATE).is_file() for name in CHECKPOINT_DIRS) or any(
            (p / CHECKPOINT_STATE).is_file() for p in self.path.glob(f"{TMP_PREFIX}*"))

    def check_same_config(self, cfg: RunConfig) -> None:
        """Fail when the directory holds a run of a different config (so results never mix)."""
        if not self.config_path.is_file():
            return
        stored, new = identity(read_json(self.config_path)), identity(to_dict(cfg))
        diff = [k for k in sorted(set(stored) | set(new)) if stored.get(k) != new.get(k)]
        if diff:
            shown = "; ".join(f"{k}: stored {stored.get(k)!r}, now {new.get(k)!r}" for k in diff[:6])
            raise RunDirError(
                f"{self.path} holds a run with a different config ({shown}). Use another --out or --variant, "
                "or --force to delete it and start over."
            )

    def create(self, cfg: RunConfig, task: TaskSpec) -> None:
        """Write ``config.json`` and ``meta.json`` (on a resume: keep the creation record, append this start)."""
        self.path.mkdir(parents=True, exist_ok=True)
        atomic_write_json(self.config_path, to_dict(cfg))
        meta_path = self.path / META_FILE
        meta = run_meta(cfg, task)
        if meta_path.is_file():  # keep the original creation record, note the resume
            old = read_json(meta_path)
            start = {k: v for k, v in meta.items() if k not in ("schema", "task", "method")}
            entries = {k: old.get(k, meta[k]) for k in ("task", "method")}  # a schema-1 meta.json gains them
            meta = {**old, "schema": max(int(old.get("schema", 1)), META_SCHEMA), **entries,
                    "resumed": old.get("resumed", []) + [start]}
        atomic_write_json(meta_path, meta)

    def set_meta(self, key: str, value: Any) -> None:
        """Set one entry of ``meta.json`` (written by `create`), e.g. the ``observation`` layout once the envs exist."""
        meta_path = self.path / META_FILE
        meta = read_json(meta_path) if meta_path.is_file() else {}
        atomic_write_json(meta_path, {**meta, key: value})

    def wipe(self) -> None:
        """Delete everything in the run directory but its lock file (held by this process: `run_lock`)."""
        if not self.path.is_dir():
            return
        for p in self.path.iterdir():
            if p.name != LOCK_FILE:
                shutil.rmtree(p) if p.is_dir() and not p.is_symlink() else p.unlink()

    # --- evaluation table ---
    def read_eval(self) -> list[dict[str, float]]:
        """Rows of ``eval.csv`` (none when it is missing); a damaged line is a one-line RunDirError."""
        return read_table(self.eval_path)

    def write_eval(self, rows: list[dict[str, float]]) -> None:
        cols = list(EVAL_COLUMNS) + sorted({k for r in rows for k in r} - set(EVAL_COLUMNS))
        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=cols, extrasaction="ignore")
        writer.writeheader()
        for r in rows:
            writer.writerow({k: _fmt(r.get(k)) for k in cols})
        atomic_write_text(self.eval_path, buf.getvalue())

    def append_eval(self, row: dict[str, float]) -> None:
        self.write_eval(self.read_eval() + [row])

    @property
    def updates_path(self) -> Path:
        return self.path / UPDATES_FILE

    def read_updates(self) -> list[dict[str, float]]:
        """Rows of ``updates.csv``: one per reward-model update (losses, sizes, diagnostics)."""
        return read_table(self.updates_path)

    def append_updates(self, row: dict[str, float]) -> None:
        rows = self.read_updates() + [row]
        cols = ["step"] + sorted({k for r in rows for k in r} - {"step"})
        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=cols)
        writer.writeheader()
        for r in rows:
            writer.writerow({k: _fmt(r.get(k)) for k in cols})
        atomic_write_text(self.updates_path, buf.getvalue())

    def reset_results(self) -> list[str]:
        """Clear every results file a fresh start rewrites (eval.csv, updates.csv, TensorBoard, recordings).

        Returns what held results and was discarded (an attempt killed before its first checkpoint)."""
        discarded = []
        for name, read in (("eval", self.read_eval), ("update", self.read_updates)):
            if rows := read():
                discarded.append(f"{len(rows)} {name} rows")
        self.updates_path.unlink(missing_ok=True)
        for folder in ("tb", "recordings"):
            if (self.path / folder).is_dir():
                shutil.rmtree(self.path / folder)
        self.write_eval([])
        return discarded

    def check_fresh_start(self, first_checkpoint: int) -> None:
        """Fail (one line) when a start from step 0 would discard finished work: rows after the step of the run's
        first checkpoint (``first_checkpoint``) prove a checkpoint was written, so it was deleted or lost."""
        for path, read in ((self.eval_path, self.read_eval), (self.updates_path, self.read_updates)):
            if later := [r for r in read() if r["step"] > first_checkpoint]:
                raise RunDirError(
                    f"{self.path} has no checkpoint ({CHECKPOINT_DIRS[0]}/ and {CHECKPOINT_DIRS[1]}/ are missing), "
                    f"but {path.name} holds results up to step {int(later[-1]['step'])}, after the first checkpoint "
                    f"(step {first_checkpoint}): starting over would discard them. Restore the checkpoint, or rerun "
                    "with --force to start the run over.")

    def check_results(self, state: dict[str, Any], where: str) -> None:
        """Fail (one line) unless eval.csv and updates.csv hold every row the checkpoint ``state`` followed.

        Rows after the checkpoint's step are fine (a resume drops them and recomputes them identically)."""
        step = int(state["step"])
        for path, read, key in ((self.eval_path, self.read_eval, "eval_rows"),
                                (self.updates_path, self.read_updates, "update_rows")):
            rows = [r for r in read() if r["step"] <= step]
            expected = state.get(key)
            if expected is None:  # a checkpoint without per-table row counts: only its last evaluation step is known
                last = int(state.get("last_eval_step", 0))
                if key != "eval_rows" or last == 0 or (rows and rows[-1]["step"] == last):
                    continue
                expected = f"a row at step {last}"
            elif len(rows) == int(expected):
                continue
            else:
                expected = _rows_text(int(expected))
            found = f"{_rows_text(len(rows))} up to step {step}" if path.is_file() else "no rows (the file is missing)"
            raise RunDirError(f"{path} holds {found}, but {where} (step {step}) was written after {expected}: rows "
                              "were deleted or the file was truncated. Restore it, or rerun with --force to start "
                              "the run over.")

    def truncate_eval(self, max_step: int) -> None:
        """Drop evaluation rows written after the checkpoint a resume starts from."""
        rows = self.read_eval()
        kept = [r for r in rows if r["step"] <= max_step]
        if len(kept) != len(rows):
            self.write_eval(kept)
        updates = self.read_updates()
        if any(r["step"] > max_step for r in updates):
            self.updates_path.unlink()
            for r in updates:
                if r["step"] <= max_step:
                    self.append_updates(r)
