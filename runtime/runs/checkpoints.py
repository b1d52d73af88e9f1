"""Checkpoints: the atomic writer and swap, verification, selection on resume, and what a failed write says.

Invariant (`CHECKPOINT_INVARIANT`): at every instant at least one verified checkpoint of the latest completed
interval or the one before exists."""

from __future__ import annotations

import contextlib
import errno
import json
import os
import shutil
import tempfile
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from core.fetch import sha256_file
from core.run_format import CHECKPOINT_DIRS, CHECKPOINT_STATE, DAMAGED_PREFIX, TMP_PREFIX, TRASH_PREFIX
from runtime.runs.errors import CheckpointDamaged, RunDirError, RunWriteError
from runtime.runs.identity import json_digest
from runtime.runs.io import _UMASK, atomic_write_json
from runtime.runs.rundir import RunDir

CHECKPOINT_INVARIANT = (
    "at every instant at least one verified checkpoint of the latest completed interval or the one before exists"
)
"""What the swap keeps true, a kill at any file event included (among checkpoint/, checkpoint.prev/ and a complete
temp folder): a copy is deleted or demoted only while a newer verified one exists; a damaged one is set aside."""


def _exists(path: Path) -> bool:
    return path.exists() or path.is_symlink()


def _remove(path: Path) -> None:
    shutil.rmtree(path) if path.is_dir() and not path.is_symlink() else path.unlink()


def _set_aside(run: RunDir, path: Path) -> Path:
    """Rename damaged checkpoint ``path`` to the first free ``checkpoint.damaged-N``: kept, out of every swap."""
    n = 1
    while _exists(run.path / f"{DAMAGED_PREFIX}{n}"):
        n += 1
    aside = run.path / f"{DAMAGED_PREFIX}{n}"
    os.rename(path, aside)
    return aside


def _swap_in(run: RunDir, new: Path, log: Any, verified: bool) -> None:
    """Make complete checkpoint ``new`` the run's ``checkpoint/``; the one there becomes ``checkpoint.prev/``.

    ``checkpoint/`` is demoted (and ``checkpoint.prev/`` deleted) only once it verifies (``verified``: it did, just
    now); a damaged one is set aside instead and ``checkpoint.prev/`` kept, so the only intact copy is never lost."""
    final, prev = (run.path / name for name in CHECKPOINT_DIRS)
    trash = None
    if _exists(final):
        intact = verified
        if not intact:
            try:
                verify_checkpoint(final)
                intact = True
            except CheckpointDamaged as err:
                aside = _set_aside(run, final)
                log(f"[notice] {run.path}: {err}; set aside as {aside.name}/ (kept for inspection), "
                    f"{prev.name}/ kept")
        if intact:
            if new != prev and _exists(prev):
                trash = run.path / f"{TRASH_PREFIX}{prev.name}-{uuid.uuid4().hex[:8]}"
                os.rename(prev, trash)
            if new == prev:  # an intact checkpoint/ older than checkpoint.prev/ (never written so): superseded
                trash = run.path / f"{TRASH_PREFIX}{final.name}-{uuid.uuid4().hex[:8]}"
                os.rename(final, trash)
            else:
                os.rename(final, prev)
    os.rename(new, final)
    if trash is not None:
        _remove(trash)


class CheckpointWriter:
    """Writes a checkpoint into a fresh folder, lists its files' sizes and digests, then swaps it in by renames.

    The newest complete checkpoint is ``checkpoint/``, the one before it ``checkpoint.prev/``; `_swap_in` keeps
    `CHECKPOINT_INVARIANT`: once its state.json is written the temp folder is a complete checkpoint a rerun resumes
    from, and what the swap demotes is verified first.
    """

    def __init__(self, run: RunDir, log: Any = print) -> None:
        self.run, self.log = run, log
        self.complete = False
        self.tmp = Path(tempfile.mkdtemp(dir=run.path, prefix=TMP_PREFIX))
        os.chmod(self.tmp, 0o777 & ~_UMASK)

    def file(self, name: str) -> Path:
        return self.tmp / name

    def commit(self, state: dict[str, Any]) -> None:
        """Write ``state.json`` last (with the file list and its own digest) and swap folders."""
        files = {p.name: {"size": p.stat().st_size, "sha256": sha256_file(p)}
                 for p in sorted(self.tmp.iterdir()) if p.is_file()}
        state = {**state, "files": files}
        state["digest"] = json_digest(state)
        atomic_write_json(self.tmp / CHECKPOINT_STATE, state)
        self.complete = True
        _swap_in(self.run, self.tmp, self.log, verified=False)

    def abort(self) -> None:
        """Remove the temp folder of a checkpoint that failed before it was complete; a complete one (the swap
        failed) stays: the rerun resumes from it."""
        if not self.complete:
            shutil.rmtree(self.tmp, ignore_errors=True)


def verify_checkpoint(ckpt: Path) -> dict[str, Any]:
    """The checkpoint's state after checking state.json's digest and every listed file; else CheckpointDamaged."""
    where = f"{ckpt.name}/state.json"
    if not ckpt.is_dir():
        raise CheckpointDamaged(f"{ckpt.name} is not a folder")
    try:
        state = json.loads((ckpt / CHECKPOINT_STATE).read_text())
    except FileNotFoundError:
        raise CheckpointDamaged(f"{where} is missing") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise CheckpointDamaged(f"{where} is unreadable ({type(err).__name__})") from None
    if not isinstance(state, dict) or not isinstance(state.get("files"), dict) or "digest" not in state:
        raise CheckpointDamaged(f"{where} lists no file digests (damaged, or written by an older harness)")
    body = {k: v for k, v in state.items() if k != "digest"}
    if json_digest(body) != state["digest"]:
        raise CheckpointDamaged(f"{where} was modified after it was written (its digest does not match)")
    if not isinstance(state.get("step"), int):
        raise CheckpointDamaged(f"{where} holds no step")
    for name, rec in state["files"].items():
        path = ckpt / name
        if not path.is_file():
            raise CheckpointDamaged(f"{ckpt.name}/{name} is missing")
        size = path.stat().st_size
        if size != rec["size"]:
            raise CheckpointDamaged(f"{ckpt.name}/{name} has {size} bytes, {rec['size']} were written")
        if sha256_file(path) != rec["sha256"]:
            raise CheckpointDamaged(f"{ckpt.name}/{name} fails its sha256 check")
    return state


@dataclass
class CheckpointScan:
    """Every checkpoint of a run directory, verified: the intact ones newest first, the damaged ones with why."""

    intact: list[tuple[Path, dict[str, Any]]]
    damaged: list[tuple[Path, str]]


def scan_checkpoints(run: RunDir) -> CheckpointScan:
    """Verify ``checkpoint/``, ``checkpoint.prev/`` and every complete temp folder (a swap cut short); reads only."""
    candidates = [run.path / name for name in CHECKPOINT_DIRS if _exists(run.path / name)]
    candidates += sorted(p for p in run.path.glob(f"{TMP_PREFIX}*") if (p / CHECKPOINT_STATE).is_file())
    intact, damaged = [], []
    for ckpt in candidates:
        try:
            intact.append((ckpt, verify_checkpoint(ckpt)))
        except CheckpointDamaged as err:
            damaged.append((ckpt, str(err)))
    intact.sort(key=lambda c: -int(c[1]["step"]))  # stable: checkpoint/ before a temp folder of the same step
    return CheckpointScan(intact, damaged)


def select_checkpoint(run: RunDir, digest: str, log: Any = print,
                      scan: CheckpointScan | None = None) -> tuple[Path, dict[str, Any]] | None:
    """The newest intact checkpoint of ``run`` and its state, or None when the run has none at all.

    Any damage found (the previous checkpoint's too) is a notice naming the file; a complete temp folder is the
    newest checkpoint when a kill cut its swap short. Damage with no intact checkpoint, or a checkpoint written by a
    different config (``digest``), is a one-line RunDirError. Reads only: `settle_checkpoints` arranges the folders.
    """
    scan = scan or scan_checkpoints(run)
    final, prev = (run.path / name for name in CHECKPOINT_DIRS)
    notes = [f"{final.name}/ is missing (deleted, or a crash during a checkpoint swap)"] if (
        not _exists(final) and _exists(prev)) else []
    notes += [why for _, why in scan.damaged]
    if not scan.intact:
        if notes:
            raise RunDirError(f"{run.path} has no intact checkpoint ({'; '.join(notes)}). "
                              "Rerun with --force to start the run over.")
        return None
    ckpt, state = scan.intact[0]
    if state.get("config_digest") != digest:
        raise RunDirError(
            f"{ckpt} was written by a run of a different config than the one asked for now (config.json "
            "was changed or replaced?). Restore the run's config, use another --out, or --force to start over."
        )
    if ckpt.name.startswith(TMP_PREFIX):
        notes.append(f"{ckpt.name}/ is a complete checkpoint whose swap into {final.name}/ was cut short")
    if notes:
        log(f"[notice] {run.path}: {'; '.join(notes)}; resuming from {ckpt.name}/ (step {state['step']})")
    return ckpt, state


def settle_checkpoints(run: RunDir, scan: CheckpointScan, chosen: tuple[Path, dict[str, Any]] | None,
                       log: Any = print) -> tuple[Path, dict[str, Any]] | None:
    """Arrange the run's checkpoints once ``chosen`` (`select_checkpoint`'s, None: a fresh start) is settled on,
    before anything else is written: damaged copies set aside (reported), ``chosen`` made ``checkpoint/`` (a swap
    cut short finished), then leftovers removed. Returns ``chosen`` at its place now."""
    for path, _ in scan.damaged:
        aside = _set_aside(run, path)
        log(f"[notice] {run.path}: the damaged {path.name}/ is set aside as {aside.name}/ (kept for inspection; "
            "delete it when done)")
    final = run.path / CHECKPOINT_DIRS[0]
    if chosen is not None:
        if chosen[0] != final:
            _swap_in(run, chosen[0], log, verified=True)  # what is left in checkpoint/ verified in the scan
        chosen = (final, chosen[1])
        for path, _ in scan.intact:  # complete temp folders older than the chosen checkpoint: superseded
            if path.name.startswith(TMP_PREFIX) and _exists(path):
                _remove(path)
    clean_stale_tmp(run)
    return chosen


def _size_text(n: int) -> str:
    for unit, size in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= size:
            return f"{n / size:.1f} {unit}"
    return f"{n} bytes"


def _free_bytes(path: Path) -> int | None:
    for folder in (path, *path.parents):
        if folder.is_dir():
            with contextlib.suppress(OSError):
                return shutil.disk_usage(folder).free
            return None
    return None


WRITE_FAILURES = {errno.ENOSPC: "free some space", errno.EDQUOT: "free some space (or raise the disk quota)",
                  errno.EROFS: "make {folder} writable", errno.EACCES: "make {folder} writable",
                  errno.EPERM: "make {folder} writable"}
"""The errors of a write that fails for want of space or permission, and what to do about each."""


def write_failure(run: RunDir, err: OSError, checkpoint_step: int | None = None) -> RunWriteError | None:
    """The one-line error of a write in ``run`` that failed for a full disk or a read-only folder (None for any
    other OSError): what could not be written, the space a checkpoint needs, what to do, and the step the same
    command resumes from (``checkpoint_step``: the failed write was that step's checkpoint)."""
    if err.errno not in WRITE_FAILURES:
        return None
    try:
        intact = scan_checkpoints(run).intact if run.path.is_dir() else []
    except (OSError, RunDirError):
        intact = []
    name = err.filename if isinstance(err.filename, str) and err.filename else None  # (it may be a descriptor)
    target = f"the checkpoint of step {checkpoint_step} in {run.path}/" if checkpoint_step is not None else (
        name or f"{run.path}/")
    folder = Path(name).parent if name and checkpoint_step is None else run.path
    why = err.strerror or os.strerror(err.errno or 0)
    if err.errno in (errno.ENOSPC, errno.EDQUOT):
        space = []
        if checkpoint_step is not None and intact:  # about the size of the last one (the buffer only grows)
            _, state = intact[0]
            space.append(f"it needs about {_size_text(sum(f['size'] for f in state['files'].values()))}")
        if (free := _free_bytes(run.path)) is not None:
            space.append(f"{_size_text(free)} free")
        why += f"; {', '.join(space)}" if space else ""
    resume = (f"it resumes from the last checkpoint (step {intact[0][1]['step']})" if intact
              else "it starts the run over from step 0 (no checkpoint was written yet)")
    remedy = WRITE_FAILURES[err.errno].format(folder=folder)
    return RunWriteError(f"cannot write {target} ({why}): {remedy}, then rerun the same command: {resume}")


def latest_checkpoint(run: RunDir) -> Path | None:
    """The newest checkpoint folder with a state.json (unverified: for status displays)."""
    for name in CHECKPOINT_DIRS:
        if (run.path / name / CHECKPOINT_STATE).is_file():
            return run.path / name
    return None


def clean_stale_tmp(run: RunDir) -> None:
    """Remove what a killed process left that is no checkpoint: half-written temp folders (no state.json; a complete
    one is a candidate, see `settle_checkpoints`), superseded folders being deleted, half-written files."""
    for p in run.path.glob(f"{TMP_PREFIX}*"):
        if not (p / CHECKPOINT_STATE).is_file():
            shutil.rmtree(p, ignore_errors=True)
    for p in run.path.glob(f"{TRASH_PREFIX}*"):
        shutil.rmtree(p, ignore_errors=True) if p.is_dir() and not p.is_symlink() else p.unlink(missing_ok=True)
    for p in run.path.glob(".*.tmp"):
        p.unlink(missing_ok=True)
