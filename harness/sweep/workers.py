"""Executing one run inside a worker process or a Ray task: the worker's environment, output and lock.

`execute_run` is the body of both backends: it resolves the run's config from its payload
(`runtime.config.from_dict`), trains it under an exclusive per-directory lock with its output in the run's
log, and records running, then complete or failed, in the sweep's state file. A local worker
(`local_child`) is pinned to its cores and dies with the sweep process.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import time
import traceback
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from harness.sweep.store import StateStore, this_host
from runtime.config import from_dict
from runtime.runs import RunLocked, run_dir, run_lock
from runtime.stops import RunStopped


def worker_env(threads: int = 1, base: dict[str, str] | None = None) -> dict[str, str]:
    """Environment of a worker: XLA, OpenMP, MKL and OpenBLAS limited to ``threads`` (1: single-threaded)."""
    base = dict(os.environ if base is None else base)
    flags = [f for f in base.get("XLA_FLAGS", "").split()
             if not f.startswith(("--xla_cpu_multi_thread_eigen", "intra_op_parallelism_threads"))]
    flags += [f"--xla_cpu_multi_thread_eigen={'true' if threads > 1 else 'false'}",
              f"intra_op_parallelism_threads={threads}"]
    env = {"XLA_FLAGS": " ".join(flags), "PYTHONUNBUFFERED": "1"}
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMEXPR_NUM_THREADS",
                "VECLIB_MAXIMUM_THREADS"):
        env[var] = str(threads)
    return env


@contextlib.contextmanager
def _redirect_output(path: Path) -> Iterator[None]:
    """Send this process's stdout and stderr (Python and C level) to ``path`` (appending), then restore them."""
    path.parent.mkdir(parents=True, exist_ok=True)
    for s in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            s.flush()
    with open(path, "a", buffering=1) as f:
        saved = [os.dup(1), os.dup(2)]
        old = sys.stdout, sys.stderr
        os.dup2(f.fileno(), 1)
        os.dup2(f.fileno(), 2)
        sys.stdout = sys.stderr = f
        try:
            yield
        finally:
            f.flush()
            sys.stdout, sys.stderr = old
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)


def execute_run(payload: dict[str, Any]) -> dict[str, Any]:
    """Train one planned run (the body of a local worker and of a Ray task) and record its state.

    ``payload``: ``id``, ``config`` (`to_dict` of the RunConfig, ``out`` absolute), ``state_root``,
    ``attempt``, ``cores``. Output goes to the run's log; the state file says running, then complete
    (with steps, final metrics and wall time) or failed (with the error); locked (RunLocked raised) when another
    process trains the run directory.
    """
    store = StateStore(payload["state_root"])
    rid = payload["id"]
    cfg = from_dict(payload["config"])
    t0 = time.time()
    log_path = store.log_path(rid)
    with _redirect_output(log_path):
        print(f"=== {time.strftime('%Y-%m-%d %H:%M:%S')} run {rid} attempt {payload.get('attempt', 1)} "
              f"on {this_host()} pid {os.getpid()} cores {payload.get('cores')}", flush=True)
        try:
            from runtime.training import train

            with run_lock(run_dir(cfg)):  # before "running" is recorded: a run another process trains is left alone
                store.update(rid, state="running", host=this_host(), pid=os.getpid(), cores=payload.get("cores"),
                             attempt=payload.get("attempt", 1), started=t0, ended=None, error=None,
                             log=str(log_path))
                result = train(cfg, log=lambda *a: print(*a, flush=True))
        except RunLocked as err:
            print(f"[locked] {err}", flush=True)
            store.update(rid, state="locked", error=str(err), attempt=payload.get("attempt", 1), ended=time.time())
            raise
        except (KeyboardInterrupt, RunStopped) as err:  # a stop: the run's checkpoint lets a rerun resume it
            kept = err.checkpoint_step if isinstance(err, RunStopped) else None
            print(f"[stopped] {err}" if isinstance(err, RunStopped) else "[interrupted]", flush=True)
            store.update(rid, state="interrupted", ended=time.time(), wall_s=round(time.time() - t0, 1),
                         checkpoint_step=kept)
            raise
        except BaseException as err:
            traceback.print_exc()
            text = err.for_run() if hasattr(err, "for_run") else str(err)  # missing weights: the hint a sweep takes
            store.update(rid, state="failed", error=f"{type(err).__name__}: {text}".strip()[:2000],
                         ended=time.time(), wall_s=round(time.time() - t0, 1))
            raise
        out = {"status": result.status, "steps": result.steps, "final": result.final, "path": str(result.path)}
        store.update(rid, state="complete", ended=time.time(), wall_s=round(time.time() - t0, 1), **out)
    return out


def _die_with_parent(parent_pid: int) -> None:
    """End this worker when the sweep process dies (SIGKILL included): PR_SET_PDEATHSIG, plus a watchdog."""
    with contextlib.suppress(Exception):
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG
    if os.getppid() != parent_pid:
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(1.0)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, daemon=True, name="sweep-parent-watch").start()


def local_child(payload: dict[str, Any]) -> None:
    """Entry point of a local worker process: follow the parent, pin to the cores, run, exit 0/1."""
    _die_with_parent(payload["parent_pid"])
    # the terminal's Ctrl-C reaches every process of its group: the driver stops its workers with SIGTERM instead,
    # once each (a second signal would stop a worker at once, before its checkpoint)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if payload.get("cores"):
        os.sched_setaffinity(0, payload["cores"])
    try:
        execute_run(payload)
    except RunLocked:
        sys.exit(3)  # recorded as locked: not a failure to retry
    except RunStopped as err:
        sys.exit(err.exit_code)
    except KeyboardInterrupt:
        sys.exit(130)
    except BaseException:  # noqa: BLE001  (recorded in the state file and the log by execute_run)
        sys.exit(1)


def ray_task(payload: dict[str, Any]) -> dict[str, Any]:
    """Body of a Ray task: `execute_run`; a failure is re-raised as one line (the traceback is in the log)."""
    try:
        return execute_run(payload)
    except Exception as err:  # noqa: BLE001
        raise RuntimeError(f"{type(err).__name__}: {err}") from None


