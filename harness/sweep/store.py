"""Sweep state: the ``<out>/.sweep`` folder (`StateStore`) and what a run looks like now (`observe`).

``<out>/.sweep/runs/<id>.json`` records each run's state (queued, running, complete, failed, interrupted)
with host, pid, cores, times and the final metric, written atomically; ``<out>/.sweep/logs/<id>.log`` holds
the run's output; ``<out>/.sweep/sweep-<hash>.json`` is the manifest of a sweep. The run directory stays the
source of truth: ``summary.json`` marks a complete run, checkpoints let an incomplete one resume, and a
directory that holds a different config (e.g. an earlier sweep's, with another fixed override) is reported
as a ``conflict``.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import socket
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from core.run_format import CHECKPOINT_STATE
from harness.sweep.expand import PlannedRun
from harness.sweep.spec import SweepSpec
from runtime.runs import RunDir, RunDirError, atomic_write_json, latest_checkpoint, lock_holder, read_json

SWEEP_DIR = ".sweep"
"""Folder under ``--out`` with the sweep's manifests, per-run state files and logs."""


class StateStore:
    """The ``<out>/.sweep`` folder: one atomic JSON state file and one log per run id, and manifests."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root).absolute()

    @classmethod
    def for_out(cls, out: str | Path) -> StateStore:
        return cls(Path(out) / SWEEP_DIR)

    def state_path(self, run_id_: str) -> Path:
        return self.root / "runs" / f"{run_id_}.json"

    def log_path(self, run_id_: str) -> Path:
        return self.root / "logs" / f"{run_id_}.log"

    def read(self, run_id_: str) -> dict[str, Any]:
        p = self.state_path(run_id_)
        if not p.is_file():
            return {}
        try:
            return dict(read_json(p))
        except (RunDirError, OSError):
            return {}

    def update(self, run_id_: str, **fields: Any) -> dict[str, Any]:
        state = {**self.read(run_id_), **fields, "updated": time.time()}
        atomic_write_json(self.state_path(run_id_), state)
        return state

    def ids(self) -> list[str]:
        return sorted(p.stem for p in (self.root / "runs").glob("*.json"))

    def write_manifest(self, runs: Sequence[PlannedRun], spec: SweepSpec, backend: str) -> Path:
        key = hashlib.sha256(",".join(sorted(r.id for r in runs)).encode()).hexdigest()[:10]
        path = self.root / f"sweep-{key}.json"
        atomic_write_json(path, {
            "grids": list(spec.names), "backend": backend, "command": sys.argv, "created": time.time(),
            "overrides": {k: str(v) for k, v in spec.overrides.items()},
            "runs": [{"id": r.id, "run": r.name, "path": str(r.path)} for r in runs],
        })
        return path


def this_host() -> str:
    return socket.gethostname()


def _pid_alive(pid: Any) -> bool:
    try:
        os.kill(int(pid), 0)
    except (ProcessLookupError, ValueError, TypeError):
        return False
    except PermissionError:
        return True
    return True


@dataclass
class RunStatus:
    """What a run looks like now, from its run directory and its state file."""

    state: str
    """complete, running, queued, partial (resumable checkpoint), pending, failed, interrupted, conflict or locked
    (trained by a process outside this sweep's record: a ``harness run``, another sweep)."""
    steps: int | None = None
    total: int | None = None
    final: float | None = None
    wall_s: float | None = None
    error: str | None = None
    where: str = ""


def _progress_steps(rd: RunDir) -> int | None:
    ckpt = latest_checkpoint(rd) if rd.path.is_dir() else None
    if ckpt is not None:
        with contextlib.suppress(RunDirError, OSError, KeyError, TypeError, ValueError):
            return int(read_json(ckpt / CHECKPOINT_STATE)["step"])
    with contextlib.suppress(RunDirError, OSError, ValueError, KeyError):
        rows = rd.read_eval()
        if rows:
            return int(rows[-1]["step"])
    return None


def final_metric(final: dict[str, Any] | None, metric: str) -> float | None:
    """``metric``'s value in a run's final evaluation (``final`` of summary.json or the state file): the success
    rate for ``success``, else the mean return; None when it is not there."""
    final = final or {}
    value = final.get("success_rate" if metric == "success" else "return_mean")
    return None if value is None else float(value)


def observe(run: PlannedRun, store: StateStore) -> RunStatus:
    """The run's state now: its directory decides complete/partial/conflict, the state file the rest."""
    rd = RunDir(run.path)
    st = store.read(run.id)
    total = run.cfg.steps
    if rd.path.is_dir():
        try:
            rd.check_same_config(run.cfg)
            if rd.is_complete():
                summary = read_json(rd.summary_path)
                return RunStatus("complete", int(summary.get("steps", 0)), total,
                                 final_metric(summary.get("final"), run.metric), summary.get("wall_time_s"))
        except RunDirError as err:
            return RunStatus("conflict", total=total, error=str(err))
    steps = _progress_steps(rd)
    state = st.get("state")
    where = f"{st.get('host', '')}:{st.get('pid', '')}" if st.get("pid") else ""
    holder = lock_holder(rd.path)
    if holder is not None and not (state == "running" and holder.startswith(f"pid {st.get('pid')} ")):
        return RunStatus("locked", steps, total, None, None, f"{rd.path} is being trained by {holder}", holder)
    if state == "locked":  # the process that held it has ended: what the directory says
        state = None
    if state in ("running", "queued"):
        local = st.get("host") in (None, this_host())
        pid = st.get("pid") if state == "running" else st.get("driver_pid")
        if local and pid is not None and not _pid_alive(pid):
            state = "interrupted"
    elif state not in ("failed", "interrupted"):
        state = "partial" if steps else "pending"
    return RunStatus(state, steps, total, None, st.get("wall_s"), st.get("error"), where)


def fmt_wall(seconds: Any) -> str:
    if seconds is None:
        return ""
    s = float(seconds)
    return f"{s:.0f}s" if s < 120 else f"{s / 60:.1f}m" if s < 7200 else f"{s / 3600:.1f}h"
