"""`train`: start, resume or skip one run in its run directory (locked while it trains), from a resolved config.

The run itself is a `runtime.session.TrainingSession`; here: the run directory's checks before anything is
written (config identity, the checkpoint to resume from and the tables it followed), and one-line errors for a
full disk or a read-only folder.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import tasks as task_registry
from core.run_format import SUMMARY_NO_OP
from runtime import agents as agent_lib
from runtime.config import RunConfig, check_devices, check_views
from runtime.observations import observation_meta
from runtime.runs import (
    RunDir,
    RunDirError,
    column_name,
    config_digest,
    read_json,
    run_dir,
    run_lock,
    scan_checkpoints,
    select_checkpoint,
    settle_checkpoints,
    write_failure,
)
from runtime.session import TrainingSession
from runtime.stops import RunStopped, stop_on_signals
from tasks.base import TaskSpec


@dataclass
class RunResult:
    """What `train` returns: where the run lives and how it ended."""

    path: Path
    status: str
    """``complete`` (trained now), ``skipped`` (was complete already) or ``resumed`` (finished after resume)."""
    steps: int
    final: dict[str, float]
    no_op: str | None = None
    """Why the run's VLM method never acted (`runtime.activity.no_op_reason`); None when it did or has none."""


def train(cfg: RunConfig, force: bool = False, log: Any = print) -> RunResult:
    """Train and evaluate one run; resume an incomplete run, skip a complete one (unless ``force``).

    The run directory is locked while it trains (RunLocked, a RunDirError, when another process has it)."""
    check_devices(cfg)  # cuda without CUDA fails here, before a run directory exists
    task = task_registry.get_task(cfg.suite, cfg.task).configured(cfg.suite_config)  # a missing asset fails here
    check_views(cfg, task)  # a view the task's rig lacks fails before a run directory exists
    if cfg.steps is None:
        cfg = replace(cfg, steps=task.paper_budget)
    assert cfg.steps is not None
    unit = agent_lib.rollout_transitions(cfg)  # the agent collects whole rollouts of this many transitions
    if cfg.steps % unit:
        rounded = -(-cfg.steps // unit) * unit
        log(f"[note] steps={cfg.steps} rounded up to {rounded}, a multiple of the rollout size {unit}")
        cfg = replace(cfg, steps=rounded)
    run = RunDir(run_dir(cfg))
    digest = config_digest(cfg)
    if not force and (skipped := _skip_complete(run, cfg, digest, log)):  # a complete run is only read, not locked
        return skipped
    with run_lock(run.path):  # one process per run directory: a second one fails here, naming the holder
        return _train_locked(cfg, task, run, digest, unit, force, force or run.is_new(), log)


def _skip_complete(run: RunDir, cfg: RunConfig, digest: str, log: Any) -> RunResult | None:
    """The result of ``run`` when it is complete (after checking it is this config's); else None."""
    if not run.path.exists():
        return None
    run.check_same_config(cfg)
    if not run.is_complete():
        return None
    summary = read_json(run.summary_path)
    if summary.get("config_digest", digest) != digest:
        raise RunDirError(f"{run.path} holds a complete run of a different config than the one asked for "
                          "now (config.json was changed or replaced?). Use another --out, or --force.")
    log(f"[skip] {run.path} is complete ({summary.get('steps')} steps); --force reruns it")
    return RunResult(run.path, "skipped", int(summary.get("steps", 0)), summary.get("final", {}),
                     summary.get(SUMMARY_NO_OP))


def _train_locked(cfg: RunConfig, task: TaskSpec, run: RunDir, digest: str, unit: int, force: bool, created: bool,
                  log: Any) -> RunResult:
    """`train` once the run directory's lock is held; a write that fails for a full disk or a read-only folder is
    one line (a RunWriteError) saying what could not be written and the step the same command resumes from."""
    try:
        return _start_or_resume(cfg, task, run, digest, unit, force, created, log)
    except OSError as err:
        if (failure := write_failure(run, err)) is None:
            raise
        raise failure from None


def _start_or_resume(cfg: RunConfig, task: TaskSpec, run: RunDir, digest: str, unit: int, force: bool,
                     created: bool, log: Any) -> RunResult:
    """Check what the run directory holds, then start, resume or skip."""
    if force:
        run.wipe()
    elif skipped := _skip_complete(run, cfg, digest, log):  # completed by another process before the lock
        return skipped
    chosen = None
    if not created:  # (a forced start wiped everything)
        scan = scan_checkpoints(run)  # a complete temp folder (a kill cut its swap short) is a candidate
        # before config.json is rewritten: a mismatch changes nothing
        chosen = select_checkpoint(run, digest, log, scan)
        if chosen is not None:
            run.check_results(chosen[1], f"{chosen[0].name}/")
        else:  # rows past the first checkpoint's step prove one was written: a fresh start would discard them
            run.check_fresh_start(min(int(cfg.steps or 0), -(-cfg.checkpoint.every // unit) * unit))
        # the first writes: damaged copies set aside, the chosen checkpoint made checkpoint/, leftovers removed
        chosen = settle_checkpoints(run, scan, chosen, log)
    try:
        run.create(cfg, task)
        # a fresh start clears what an attempt killed before its first checkpoint wrote (before the logger opens tb/)
        discarded = run.reset_results() if chosen is None else []
        session = TrainingSession(cfg, task, run, log)
        run.set_meta("observation", observation_meta(task, session.visual))  # widths, encoder, what f(s) reads
    except BaseException:
        if created:  # a setup failure (missing weights, no GL) leaves no half-made run dir to trip the rerun
            shutil.rmtree(run.path, ignore_errors=True)
            root, parent = Path(cfg.out).resolve(), run.path.resolve().parent
            while parent != root and root in parent.parents and not any(parent.iterdir()):
                parent.rmdir()
                parent = parent.parent
        raise
    status = "complete"
    if chosen is not None:
        session.restore(*chosen)
        run.truncate_eval(session.steps)
        status = "resumed"
        log(f"[resume] {run.path} from step {session.steps}")
    elif not created:  # a rerun with nothing to resume says so, and what it discards
        dropped = f", discarding {', '.join(discarded)}" if discarded else ""
        log(f"[notice] {run.path} has no checkpoint to resume: starting from step 0{dropped}")
    column = column_name(cfg.variant, cfg.label)
    variant = f"/{column}" if column else ""
    log(f"[run] {task.key} method={cfg.method}{variant} agent={agent_lib.agent_kind(cfg)} "
        f"seed={cfg.seed} steps={cfg.steps} -> {run.path}")
    _learn_until_stopped(session)
    summary = read_json(run.summary_path)
    if summary.get(SUMMARY_NO_OP):
        log(f"[no-op] {summary[SUMMARY_NO_OP]}")
    return RunResult(run.path, status, int(summary["steps"]), summary["final"], summary.get(SUMMARY_NO_OP))


def _learn_until_stopped(session: TrainingSession) -> None:
    """Train under `stop_on_signals`: a first SIGINT/SIGTERM ends the run with a checkpoint at the next rollout
    boundary (RunStopped); a second one at once, also a RunStopped, saying which checkpoint is kept."""
    with stop_on_signals() as stop:
        session.stop = stop
        stop.step = lambda: session.steps
        try:
            session.learn()
        except KeyboardInterrupt:
            kept = session.last_ckpt_step if session.last_ckpt_step > 0 else None
            raise RunStopped(session.run.path, stop.signal or "SIGINT", session.steps, kept, immediate=True) from None
