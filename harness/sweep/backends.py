"""Backends: run a sweep's planned runs in local worker processes (`run_local`) or as Ray tasks (`run_ray`).

``local`` (default): one fresh worker process per run (spawn), at most ``--workers`` at a time, each pinned
with ``sched_setaffinity`` to its share of this machine's cores and single-threaded (XLA, OpenMP, MKL), so
two runs use two cores; a worker dies with the sweep process. ``ray``: each run is a Ray task with
``--cpus-per-run`` CPUs and ``--gpus-per-run`` (fractional) GPUs on the cluster at ``--address``; the out
directory must be on a path every node shares. Both retry a failed run ``--retries`` times.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import time
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from core.config import to_dict
from harness.sweep.expand import PlannedRun
from harness.sweep.store import StateStore, final_metric, fmt_wall, this_host
from harness.sweep.values import SweepError
from harness.sweep.workers import local_child, ray_task, worker_env

BACKENDS = ("local", "ray")
RAY_EXTRA = "ray[default]>=2.9"
"""The optional dependency of the Ray backend (``pip install 'mvr-harness[ray]'``)."""
FINAL_STATES = ("complete", "failed", "interrupted", "conflict", "locked")
REPO_ROOT = Path(__file__).resolve().parents[2]
"""This checkout's root, put on the PYTHONPATH of Ray tasks."""


@dataclass
class Outcome:
    """How a run of this sweep ended: complete, skipped (complete before), failed, interrupted, conflict or locked
    (another process was training it: not retried)."""

    state: str
    attempts: int = 0
    error: str | None = None
    status: str | None = None


class Progress:
    """One line per run state change: ``HH:MM:SS [finished/total] id run state: detail``."""

    def __init__(self, total: int, stream: Any = None) -> None:
        self.total = total
        self.finished = 0
        self.stream = stream

    def __call__(self, run: PlannedRun, state: str, detail: str = "") -> None:
        if state in FINAL_STATES:
            self.finished += 1
        stream = self.stream or sys.stdout
        print(f"{time.strftime('%H:%M:%S')} [{self.finished}/{self.total}] {run.id} {run.name}  {state}"
              + (f": {detail}" if detail else ""), file=stream, flush=True)


def _payload(run: PlannedRun, store: StateStore, attempt: int, cores: Sequence[int] | None) -> dict[str, Any]:
    cfg = replace(run.cfg, out=str(Path(run.cfg.out).absolute()))
    return {"id": run.id, "config": to_dict(cfg), "state_root": str(store.root), "attempt": attempt,
            "cores": list(cores) if cores else None, "parent_pid": os.getpid()}


def _done_detail(run: PlannedRun, st: dict[str, Any]) -> str:
    value = final_metric(st.get("final"), run.metric)
    name = "success" if run.metric == "success" else "return"
    parts = [f"steps={st.get('steps')}"]
    if value is not None:
        parts.append(f"{name}={value:.3f}")
    if st.get("wall_s") is not None:
        parts.append(f"worker {fmt_wall(st['wall_s'])}")
    if st.get("status") not in (None, "complete"):
        parts.append(f"({st['status']})")
    return " ".join(parts)


def core_shares(workers: int, cpus_per_run: int = 1, available: Sequence[int] | None = None) -> list[tuple[int, ...]]:
    """The cores of each local worker: disjoint slices of this process's CPU set while they fit, else wrapped."""
    cores = sorted(os.sched_getaffinity(0) if available is None else available)
    return [tuple(cores[(i * cpus_per_run + j) % len(cores)] for j in range(cpus_per_run)) for i in range(workers)]


@contextlib.contextmanager
def _environ(extra: dict[str, str]) -> Iterator[None]:
    old = {k: os.environ.get(k) for k in extra}
    os.environ.update(extra)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _exit_text(code: int | None) -> str:
    if code is not None and code < 0:
        with contextlib.suppress(ValueError):
            return f"worker process killed by {signal.Signals(-code).name}"
    return f"worker process exited with status {code} before recording a result"


def settle_interrupted(run: PlannedRun, attempt: int, store: StateStore,
                       progress: Callable[[PlannedRun, str, str], None]) -> Outcome:
    """The outcome of a run still in flight when the sweep was interrupted (Ctrl-C), after its worker ended.

    A worker that recorded its run complete (this attempt) before it was stopped, e.g. one that finished
    just before the Ctrl-C and was not collected yet, made a complete run: it is reported and kept complete.
    Any other run is marked interrupted (its checkpoint lets a rerun resume it).
    """
    st = store.read(run.id)
    if st.get("state") == "complete" and st.get("attempt", attempt) == attempt:
        progress(run, "complete", _done_detail(run, st))
        return Outcome("complete", attempt, status=st.get("status"))
    kept = st.get("checkpoint_step") if st.get("state") == "interrupted" and st.get("attempt") == attempt else None
    store.update(run.id, state="interrupted", ended=time.time())
    at = f" (checkpoint at step {kept} written)" if kept is not None else ""
    progress(run, "interrupted", f"rerun the sweep to resume it from its last checkpoint{at}")
    return Outcome("interrupted", attempt)


STOP_GRACE_S = 300.0
"""How long a stopped sweep waits for its workers to write their checkpoints before it kills them."""


def _stop_workers(procs: Sequence[Any], grace: float = STOP_GRACE_S) -> None:
    """SIGTERM each worker (it checkpoints at its next rollout boundary and exits), wait up to ``grace`` seconds,
    then kill those still alive; a second Ctrl-C (or SIGTERM) kills them at once."""
    alive = [p for p in procs if p.is_alive()]
    for proc in alive:
        proc.terminate()
    if alive:
        print(f"\nstopping {len(alive)} worker(s): each writes a checkpoint at its next rollout boundary (waiting up "
              f"to {grace:.0f} s; Ctrl-C again to kill them now, losing what they trained since their last "
              "checkpoint)", file=sys.stderr, flush=True)
    deadline = time.time() + grace
    try:
        for proc in alive:
            proc.join(max(0.0, deadline - time.time()))
    except KeyboardInterrupt:
        pass
    for proc in alive:
        if proc.is_alive():
            proc.kill()
            proc.join()


def run_local(runs: Sequence[PlannedRun], store: StateStore, *, workers: int, cpus_per_run: int = 1, retries: int = 0,
              progress: Callable[[PlannedRun, str, str], None] | None = None,
              target: Callable[[dict[str, Any]], None] | None = None) -> dict[str, Outcome]:
    """Run ``runs`` in at most ``workers`` fresh spawned processes at a time, each pinned to its cores.

    A worker that dies without recording a result (killed, out of memory) fails its run; a failed run is
    queued again up to ``retries`` times. Ctrl-C ends the workers and marks their runs interrupted, except
    those whose worker recorded them complete first (`settle_interrupted`).
    """
    import multiprocessing
    from multiprocessing.connection import wait

    progress = progress or Progress(len(runs))
    target = target or local_child
    ctx = multiprocessing.get_context("spawn")
    shares = core_shares(workers, cpus_per_run)
    env = worker_env(cpus_per_run)
    if workers > 1:  # runs sharing a GPU must not each preallocate most of its memory (JAX's default)
        env["XLA_PYTHON_CLIENT_PREALLOCATE"] = "false"
    queue: deque[tuple[PlannedRun, int]] = deque((r, 1) for r in runs)
    active: dict[int, tuple[Any, PlannedRun, int]] = {}
    outcomes: dict[str, Outcome] = {}
    try:
        while queue or active:
            for slot, cores in enumerate(shares):
                if slot in active or not queue:
                    continue
                run, attempt = queue.popleft()
                store.update(run.id, state="queued", host=this_host(), driver_pid=os.getpid(), pid=None,
                             attempt=attempt, backend="local", run=run.name)
                with _environ(env):
                    proc = ctx.Process(target=target, args=(_payload(run, store, attempt, cores),),
                                       name=f"sweep-{run.id}", daemon=False)
                    proc.start()
                active[slot] = (proc, run, attempt)
                again = f", attempt {attempt}/{retries + 1}" if attempt > 1 else ""
                progress(run, "running", f"worker {slot} pid {proc.pid} cores {','.join(map(str, cores))}{again}")
            by_sentinel = {proc.sentinel: slot for slot, (proc, _, _) in active.items()}
            for sentinel in wait(list(by_sentinel), timeout=5.0):
                slot = by_sentinel[sentinel]
                proc, run, attempt = active.pop(slot)
                proc.join()
                st = store.read(run.id)
                if proc.exitcode == 0 and st.get("state") == "complete":
                    outcomes[run.id] = Outcome("complete", attempt, status=st.get("status"))
                    progress(run, "complete", _done_detail(run, st))
                    continue
                if st.get("state") == "locked" and st.get("attempt") == attempt:
                    outcomes[run.id] = Outcome("locked", attempt, st.get("error"))
                    progress(run, "locked", st.get("error") or "")
                    continue
                error = st.get("error") if st.get("state") == "failed" else _exit_text(proc.exitcode)
                store.update(run.id, state="failed", error=error, ended=time.time())
                if attempt <= retries:
                    queue.append((run, attempt + 1))
                    progress(run, "retry", f"attempt {attempt}/{retries + 1} failed: {error}")
                else:
                    outcomes[run.id] = Outcome("failed", attempt, error)
                    progress(run, "failed", f"{error} (log {store.log_path(run.id)})")
    except KeyboardInterrupt:
        _stop_workers([proc for proc, _run, _attempt in active.values()])
        for _proc, run, attempt in active.values():
            outcomes[run.id] = settle_interrupted(run, attempt, store, progress)
        raise
    return outcomes


def _import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise SweepError(f"--backend ray needs Ray, which is not installed: pip install 'mvr-harness[ray]' "
                         f"(or pip install '{RAY_EXTRA}')") from None
    return ray


def ray_env(cpus_per_run: int, gpus_per_run: float) -> dict[str, str]:
    """Environment of a Ray task: single-threaded as `worker_env`, this checkout on PYTHONPATH, and no JAX
    GPU-memory preallocation when several runs share a GPU."""
    env = worker_env(cpus_per_run, base={})
    root = str(REPO_ROOT)
    env["PYTHONPATH"] = os.pathsep.join([root, *([os.environ["PYTHONPATH"]] if os.environ.get("PYTHONPATH") else [])])
    for var in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "JAX_PLATFORMS"):
        if os.environ.get(var):
            env[var] = os.environ[var]
    if 0 < gpus_per_run < 1:
        env["XLA_PYTHON_CLIENT_PREALLOCATE"] = "false"
    return env


def run_ray(runs: Sequence[PlannedRun], store: StateStore, *, address: str, cpus_per_run: int = 1,
            gpus_per_run: float = 0.0, retries: int = 0, workers: int | None = None,
            progress: Callable[[PlannedRun, str, str], None] | None = None) -> dict[str, Outcome]:
    """Submit each run as a Ray task (``num_cpus``/``num_gpus`` per run) to the cluster at ``address``.

    ``address``: ``auto`` (the running cluster), ``host:port``, ``ray://host:port`` (Ray Client) or ``local``
    (start a cluster in this process with ``workers * cpus_per_run`` CPUs). Each task runs in a fresh worker
    process (``max_calls=1``); failures are retried by this driver ``retries`` times and listed at the end.
    """
    ray = _import_ray()
    progress = progress or Progress(len(runs))
    owns = not ray.is_initialized()
    if owns:
        kwargs: dict[str, Any] = {"log_to_driver": False}
        if address == "local":
            kwargs.update(address="local", include_dashboard=False,
                          num_cpus=workers * cpus_per_run if workers else None)
            if os.environ.get("RAY_TMPDIR"):
                kwargs["_temp_dir"] = os.environ["RAY_TMPDIR"]
        else:
            kwargs["address"] = address
        try:
            ray.init(**kwargs)
        except Exception as err:  # noqa: BLE001  (Ray raises several types: connection, auth, version)
            raise SweepError(f"cannot connect to the Ray cluster at --address {address}: {err} (clusters with token "
                             "authentication need the cluster's token here: ray get-auth-token)") from None
    remote = ray.remote(max_calls=1, max_retries=0)(ray_task)
    options = {"num_cpus": cpus_per_run, "num_gpus": gpus_per_run,
               "runtime_env": {"env_vars": ray_env(cpus_per_run, gpus_per_run)}}
    pending: dict[Any, tuple[PlannedRun, int]] = {}
    seen_running: set[tuple[str, int]] = set()
    outcomes: dict[str, Outcome] = {}

    def submit(run: PlannedRun, attempt: int) -> None:
        store.update(run.id, state="queued", host=this_host(), driver_pid=os.getpid(), pid=None, attempt=attempt,
                     backend="ray", run=run.name)
        ref = remote.options(name=f"sweep-{run.id}", **options).remote(_payload(run, store, attempt, None))
        pending[ref] = (run, attempt)
        progress(run, "queued", f"ray task, {cpus_per_run} CPU, {gpus_per_run:g} GPU"
                 + (f", attempt {attempt}/{retries + 1}" if attempt > 1 else ""))

    try:
        for r in runs:
            submit(r, 1)
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=2.0)
            for run, attempt in list(pending.values()):
                st = store.read(run.id)
                if (run.id, attempt) not in seen_running and st.get("state") == "running" \
                        and st.get("attempt") == attempt:
                    seen_running.add((run.id, attempt))
                    progress(run, "running", f"{st.get('host')} pid {st.get('pid')}")
            for ref in ready:
                run, attempt = pending.pop(ref)
                try:
                    ray.get(ref)
                except Exception as err:  # noqa: BLE001  (task error, worker crash, node loss)
                    st = store.read(run.id)
                    if st.get("state") == "locked" and st.get("attempt") == attempt:
                        outcomes[run.id] = Outcome("locked", attempt, st.get("error"))
                        progress(run, "locked", st.get("error") or "")
                        continue
                    error = st.get("error") if st.get("state") == "failed" and st.get("attempt") == attempt else None
                    error = error or str(err).strip().splitlines()[-1][:500]
                    store.update(run.id, state="failed", error=error, ended=time.time())
                    if attempt <= retries:
                        progress(run, "retry", f"attempt {attempt}/{retries + 1} failed: {error}")
                        submit(run, attempt + 1)
                    else:
                        outcomes[run.id] = Outcome("failed", attempt, error)
                        progress(run, "failed", f"{error} (log {store.log_path(run.id)})")
                    continue
                st = store.read(run.id)
                outcomes[run.id] = Outcome("complete", attempt, status=st.get("status"))
                progress(run, "complete", _done_detail(run, st))
    except KeyboardInterrupt:
        for ref, (run, attempt) in pending.items():
            with contextlib.suppress(Exception):
                ray.cancel(ref, force=True)
            outcomes[run.id] = settle_interrupted(run, attempt, store, progress)
        raise
    finally:
        if owns:
            ray.shutdown()
    return outcomes


