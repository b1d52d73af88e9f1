"""Run directories: layout, atomic writes, metadata, eval table, checkpoints and resume detection.

Layout: ``<out>/<suite>/<task>/<method>[/<variant>]/seed<k>/`` holding ``config.json``, ``meta.json``,
``eval.csv``, ``progress.json``, ``summary.json`` (only when complete), ``checkpoint/`` and ``checkpoint.prev/``
(damaged copies set aside as ``checkpoint.damaged-N/``: `CHECKPOINT_INVARIANT`), ``tb/`` and ``.lock`` (held while a
process trains there: `run_lock`).
"""

from __future__ import annotations

import contextlib
import csv
import errno
import fcntl
import hashlib
import io
import json
import os
import platform
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from core.assets import sha256_file
from runtime.config import RunConfig, flatten, to_dict

if TYPE_CHECKING:
    from tasks.base import TaskSpec

EVAL_COLUMNS = ("step", "return_mean", "return_std", "success_rate", "episodes")
VERSIONED_PACKAGES = (
    "mujoco", "metaworld", "gymnasium", "jax", "jaxlib", "flax", "sbx-rl", "stable-baselines3", "sb3-contrib",
    "torch", "numpy", "dm-control",
)
# Keys that may differ between the stored config and a rerun without it being a different run.
NON_IDENTITY_KEYS = ("out", "log.", "env.h1_ankle_mesh")  # the mesh path: its sha256 is checked
LATER_DEFAULTS: dict[str, Any] = {
    "agent.critic_net_arch": [], "agent.target_entropy_scale": 1.0, "agent.weight_decay": 0.0,
    "agent.adam_beta1": 0.9, "agent.policy_delay": 1, "agent.normalize_obs": False,
}
"""Keys added after runs existed (issue 15's agent options), part of a run's identity only away from these values
(the behaviour before them): runs made earlier keep their ids, checkpoints and directories."""


def _current_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_UMASK = _current_umask()


class RunDirError(RuntimeError):
    """A run directory that cannot be used as asked (different config, corrupt checkpoint...)."""


LABEL_SEP = "+"
"""Joins a method's variant and a sweep label in a run's column name (``views-2+w=0.5``, ``default+agent=sac``)."""


def column_name(variant: str | None, label: str | None) -> str | None:
    """The directory (and report column) name of a variant with a sweep label: ``views-2+w=0.5``, ``default+w=1``.

    The variant is the method's own (methods see only it); the label only names a swept config difference
    (w, the agent, the backbone) that the config values make, so the two runs get separate directories.
    """
    if not label:
        return variant
    return f"{variant or 'default'}{LABEL_SEP}{label}"


def run_dir(cfg: RunConfig) -> Path:
    """The directory of a run: ``<out>/<suite>/<task>/<method>[/<variant>[+<label>]]/seed<k>``."""
    column = column_name(cfg.variant, cfg.label)
    parts = [cfg.suite, cfg.task, cfg.method] + ([column] if column else []) + [f"seed{cfg.seed}"]
    return Path(cfg.out).joinpath(*parts)


# --- atomic file writes ---------------------------------------------------------------------------


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write via a temporary file in the same directory and rename, so readers never see half a file.

    A failed write (a full disk, a read-only folder) raises its OSError naming ``path``, not the temporary file."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as err:
        err.filename = str(path)
        raise
    try:
        os.chmod(tmp, 0o666 & ~_UMASK)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException as err:
        with contextlib.suppress(OSError):
            Path(tmp).unlink(missing_ok=True)
        if isinstance(err, OSError):
            err.filename, err.filename2 = str(path), None
        raise


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write_bytes(path, text.encode())


def atomic_write_json(path: Path, obj: Any) -> None:
    atomic_write_text(path, json.dumps(obj, indent=2, sort_keys=False, default=_json_default) + "\n")


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise RunDirError(f"{path} is not valid JSON ({err}); delete it or rerun with --force") from None


# --- metadata -------------------------------------------------------------------------------------


def package_versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for name in VERSIONED_PACKAGES:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "not installed"
    return out


def git_commit() -> dict[str, Any]:
    """Commit and dirty flag of the harness source tree (None outside a git checkout)."""
    root = Path(__file__).resolve().parent.parent
    try:
        commit = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                                timeout=10, check=True).stdout.strip()
        dirty = bool(subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                                    capture_output=True, text=True, timeout=10).stdout.strip())
        return {"commit": commit, "dirty": dirty}
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}


META_SCHEMA = 2
"""Version of meta.json's layout: 2 added the ``task`` and ``method`` entries reports read (issue 11)."""


def _suite_tasks(task: TaskSpec) -> list[str]:
    """The names of the task's suite in report-table order (just the task when its suite is not registered)."""
    from tasks import TASKS

    specs = [s for s in (TASKS.get(k) for k in TASKS.names()) if s.suite == task.suite]
    names = [s.name for s in sorted(specs, key=lambda s: (s.order, s.name))]
    return names if task.name in names else [*names, task.name]


def task_meta(task: TaskSpec) -> dict[str, Any]:
    """meta.json's ``task`` entry: every fact about the task that reports need, so reports never import tasks."""
    return {
        "suite": task.suite,
        "name": task.name,
        "key": task.key,
        "title": task.title or task.name,
        "domain": task.domain or task.suite,
        "group": task.group or None,
        "order": task.order,
        "suite_tasks": _suite_tasks(task),
        "metric": task.metric,
        "max_return": task.max_return,
        "success_bar": task.success_bar,
        "paper_budget": task.paper_budget,
        "episode_steps": task.episode_steps,
        "obs_dim": task.obs_dim,
        "action_dim": task.action_dim,
        "env_version": task.env_version,
        "description": task.description,
    }


def method_meta(method: str, variant: str | None, label: str | None) -> dict[str, Any]:
    """meta.json's ``method`` entry: the method's report title and column order (its registration order), the
    method's variant, the sweep label and the column (= directory) name they make."""
    from methods import METHODS

    info = METHODS.info(method)
    return {
        "name": method,
        "title": info.title,
        "order": info.order,
        "variant": variant,
        "label": label,
        "column": column_name(variant, label),
    }


def _cpu_affinity() -> list[int] | None:
    try:
        return sorted(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # not on every platform
        return None


def run_meta(cfg: RunConfig, task: TaskSpec) -> dict[str, Any]:
    """The provenance of one run start: commit, versions, machine, command, and the task and method entries."""
    commit = git_commit()
    return {
        "schema": META_SCHEMA,
        "git_commit": commit["commit"],
        "git_dirty": commit["dirty"],
        "versions": package_versions(),
        "env_version": task.env_version,
        "task": task_meta(task),
        "method": method_meta(cfg.method, cfg.variant, cfg.label),
        "gl_backend": os.environ.get("MUJOCO_GL"),
        "machine": {
            "hostname": socket.gethostname(),
            "platform": platform.platform(),
            "processor": platform.machine(),
            "cpus": os.cpu_count(),
            "cpu_affinity": _cpu_affinity(),
        },
        "command": sys.argv,
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }


# --- the run directory ----------------------------------------------------------------------------


@dataclass
class RunDir:
    """A run directory and its files."""

    path: Path

    @property
    def config_path(self) -> Path:
        return self.path / "config.json"

    @property
    def checkpoint_path(self) -> Path:
        return self.path / "checkpoint"

    @property
    def summary_path(self) -> Path:
        return self.path / "summary.json"

    @property
    def eval_path(self) -> Path:
        return self.path / "eval.csv"

    def is_complete(self) -> bool:
        return self.summary_path.is_file() and bool(read_json(self.summary_path).get("complete"))

    def is_new(self) -> bool:
        """Whether the directory holds nothing of a run yet (missing, or only its lock file)."""
        return not self.path.is_dir() or all(p.name == LOCK_FILE for p in self.path.iterdir())

    def has_checkpoint(self) -> bool:
        """Whether a checkpoint folder (or a complete temp one, a swap cut short) holds a state.json (unverified)."""
        return any((self.path / name / "state.json").is_file() for name in CHECKPOINT_DIRS) or any(
            (p / "state.json").is_file() for p in self.path.glob(f"{TMP_PREFIX}*"))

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
        meta_path = self.path / "meta.json"
        meta = run_meta(cfg, task)
        if meta_path.is_file():  # keep the original creation record, note the resume
            old = read_json(meta_path)
            start = {k: v for k, v in meta.items() if k not in ("schema", "task", "method")}
            entries = {k: old.get(k, meta[k]) for k in ("task", "method")}  # a run begun before schema 2 gains them
            meta = {**old, "schema": max(int(old.get("schema", 1)), META_SCHEMA), **entries,
                    "resumed": old.get("resumed", []) + [start]}
        atomic_write_json(meta_path, meta)

    def set_meta(self, key: str, value: Any) -> None:
        """Set one entry of ``meta.json`` (written by `create`), e.g. the ``observation`` layout once the envs exist."""
        meta_path = self.path / "meta.json"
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
        return self.path / "updates.csv"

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
            if expected is None:  # a checkpoint from before issue 14: only its last evaluation step is known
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


def _rows_text(n: int) -> str:
    return f"{n} row" if n == 1 else f"{n} rows"


def read_table(path: Path) -> list[dict[str, float]]:
    """The rows of a results table (eval.csv, updates.csv); a line that is not a row of numbers under the header
    (garbage, a truncated line, an edit) is a one-line RunDirError naming the file and the line."""
    if not path.is_file():
        return []
    fix = "restore it, or rerun with --force to start the run over"
    try:
        lines = path.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as err:
        raise RunDirError(f"{path} is unreadable ({type(err).__name__}: {err}); {fix}") from None
    rows: list[dict[str, float]] = []
    header: list[str] | None = None
    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            fields = next(csv.reader([line]), [])
        except csv.Error as err:
            raise RunDirError(f"{path}, line {n}: not a CSV row ({err}); {fix}") from None
        if header is None:
            if fields[:1] != ["step"]:
                raise RunDirError(f"{path}, line 1: {line[:60]!r} is not the table's header (step, ...); {fix}")
            header = fields
            continue
        if len(fields) != len(header):
            raise RunDirError(f"{path}, line {n}: {len(fields)} fields where the header has {len(header)} "
                              f"(truncated or edited?); {fix}")
        row = {}
        for k, v in zip(header, fields, strict=True):
            if v == "":
                continue
            try:
                row[k] = float(v)
            except ValueError:
                raise RunDirError(f"{path}, line {n}: {k} = {v[:40]!r} is not a number; {fix}") from None
        if "step" not in row:
            raise RunDirError(f"{path}, line {n}: the row has no step; {fix}")
        rows.append(row)
    return rows


def _fmt(v: float | None) -> str:
    if v is None:
        return ""
    if float(v).is_integer() and abs(v) < 1e15:
        return str(int(v))
    return f"{v:.6g}"


# --- checkpoints ----------------------------------------------------------------------------------

CHECKPOINT_DIRS = ("checkpoint", "checkpoint.prev")
"""The two newest complete checkpoints, newest first: a damaged newest one falls back to the previous one."""
TMP_PREFIX = ".checkpoint-"
"""A checkpoint being written (`CheckpointWriter`); one holding its state.json is complete, and a candidate."""
DAMAGED_PREFIX = "checkpoint.damaged-"
"""A damaged checkpoint set aside (``checkpoint.damaged-1/``, ...): kept for inspection, never read or deleted."""
TRASH_PREFIX = ".deleting-"
"""A superseded checkpoint renamed out of the way before it is deleted (a kill mid-delete leaves no half copy)."""
CHECKPOINT_INVARIANT = (
    "at every instant at least one verified checkpoint of the latest completed interval or the one before exists"
)
"""What the swap keeps true, a kill at any file event included (among checkpoint/, checkpoint.prev/ and a complete
temp folder): a copy is deleted or demoted only while a newer verified one exists; a damaged one is set aside."""


class CheckpointDamaged(RunDirError):
    """A checkpoint whose files do not match the sizes and sha256 digests its state.json lists."""


class RunWriteError(RunDirError):
    """The run directory could not be written (a full disk, a read-only folder); the run resumes once it can be."""


def json_digest(obj: Any) -> str:
    """sha256 of a JSON value's canonical text (sorted keys): what state.json's own ``digest`` covers."""
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"), default=_json_default)
    return hashlib.sha256(text.encode()).hexdigest()


OFF_SECTIONS = {"obs.": "obs.visual"}
"""Sections that are no part of a run's identity while their switch is off (empty): a state-observation run has
the id (and checkpoint digest) it had before the ``obs`` section existed."""


def identity(cfg_dict: dict[str, Any]) -> dict[str, Any]:
    """The config keys that make a run what it is (``out`` and logging settings excluded, `LATER_DEFAULTS` at their
    values too), flattened."""
    flat = flatten(cfg_dict)
    off = [prefix for prefix, switch in OFF_SECTIONS.items() if not flat.get(switch)]
    skip = (*NON_IDENTITY_KEYS, *off)
    return {k: v for k, v in sorted(flat.items()) if not any(k == p or k.startswith(p) for p in skip)
            and not (k in LATER_DEFAULTS and v == LATER_DEFAULTS[k])}


def config_digest(cfg: RunConfig | dict[str, Any]) -> str:
    """sha256 of a run config's identity keys: stored in every checkpoint and summary, checked on resume."""
    return json_digest(identity(cfg if isinstance(cfg, dict) else to_dict(cfg)))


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
        atomic_write_json(self.tmp / "state.json", state)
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
        state = json.loads((ckpt / "state.json").read_text())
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
    candidates += sorted(p for p in run.path.glob(f"{TMP_PREFIX}*") if (p / "state.json").is_file())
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


# --- the run directory's lock ----------------------------------------------------------------------

LOCK_FILE = ".lock"
"""In every run directory a process trained in: flock'ed while it trains, holding ``<pid> <host>``."""
_HELD: dict[Path, int] = {}  # run directories this process holds the lock of, with the nesting depth


class RunLocked(RunDirError):
    """Another live process trains in the run directory (it holds the directory's lock)."""


def _holder_text(data: bytes) -> str:
    pid, _, host = data.decode(errors="replace").strip().partition(" ")
    return f"pid {pid} on {host}" if pid and host else f"pid {pid}" if pid else "pid unknown"


def _acquire(path: Path) -> int:
    """Create ``path`` and take its lock file's exclusive flock; the open descriptor (RunLocked when taken)."""
    lock = path / LOCK_FILE
    while True:
        try:
            path.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise RunDirError(f"cannot create the run directory {path} ({err.strerror or err})") from None
        try:
            fd = os.open(lock, os.O_CREAT | os.O_RDWR, 0o666)
        except OSError as err:
            raise RunDirError(f"cannot open the run directory's lock file {lock} ({err.strerror or err})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _holder_text(os.pread(fd, 256, 0))
            os.close(fd)
            raise RunLocked(f"{path} is in use: another process ({holder}) is training this run now; wait for it "
                            "to end, or stop it, then rerun") from None
        except OSError:  # a filesystem without locks (some network mounts): go on unlocked
            pass
        with contextlib.suppress(FileNotFoundError):  # not replaced or removed (a wipe, a failed start) meanwhile
            if os.fstat(fd).st_ino == os.stat(lock).st_ino:
                break
        os.close(fd)
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"{os.getpid()} {socket.gethostname()}\n".encode(), 0)
    return fd


@contextlib.contextmanager
def run_lock(path: Path) -> Iterator[None]:
    """Hold the run directory's lock inside the block (created if missing); RunLocked when another process has it.

    An OS lock (flock) on ``<run>/.lock``: it dies with its process, so a SIGKILL never leaves a stale lock.
    Re-entrant within a process (a sweep worker holds it around `train`, which takes it again)."""
    key = Path(path).absolute()
    if key in _HELD:
        _HELD[key] += 1
        try:
            yield
        finally:
            _HELD[key] -= 1
        return
    fd = _acquire(key)
    _HELD[key] = 1
    try:
        yield
    finally:
        del _HELD[key]
        with contextlib.suppress(OSError):
            os.ftruncate(fd, 0)  # released: no holder named (the lock file stays; removing it would race)
        os.close(fd)


def lock_holder(path: Path) -> str | None:
    """Who holds the lock of run directory ``path`` (``pid N on HOST``), or None when no live process does."""
    try:
        fd = os.open(Path(path) / LOCK_FILE, os.O_RDONLY)
    except OSError:
        return None
    try:
        data = os.pread(fd, 256, 0)
        pid, _, host = data.decode(errors="replace").strip().partition(" ")
        if not pid:
            return None  # released (or being taken this instant)
        if host == socket.gethostname() and pid.isdigit():
            try:
                os.kill(int(pid), 0)
            except ProcessLookupError:
                return None  # killed: its lock died with it
            except PermissionError:
                pass
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return _holder_text(data)
        except OSError:
            return None
        fcntl.flock(fd, fcntl.LOCK_UN)
        return None
    finally:
        os.close(fd)


def latest_checkpoint(run: RunDir) -> Path | None:
    """The newest checkpoint folder with a state.json (unverified: for status displays)."""
    for name in CHECKPOINT_DIRS:
        if (run.path / name / "state.json").is_file():
            return run.path / name
    return None


def clean_stale_tmp(run: RunDir) -> None:
    """Remove what a killed process left that is no checkpoint: half-written temp folders (no state.json; a complete
    one is a candidate, see `settle_checkpoints`), superseded folders being deleted, half-written files."""
    for p in run.path.glob(f"{TMP_PREFIX}*"):
        if not (p / "state.json").is_file():
            shutil.rmtree(p, ignore_errors=True)
    for p in run.path.glob(f"{TRASH_PREFIX}*"):
        shutil.rmtree(p, ignore_errors=True) if p.is_dir() and not p.is_symlink() else p.unlink(missing_ok=True)
    for p in run.path.glob(".*.tmp"):
        p.unlink(missing_ok=True)
