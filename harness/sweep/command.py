"""``harness sweep``: its options, the plan and status tables, and the command that runs a sweep.

A sweep can be killed and rerun at any time: the run directory is the source of truth (``summary.json``
marks a complete run, checkpoints let an incomplete one resume; see `runtime.training`), so a rerun skips
complete runs and resumes the rest. ``harness sweep --status`` prints the summary table from the state
files and the run directories.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import tasks as task_registry
from core.config import ConfigError
from experiments import GRIDS, PAPER_GRID
from harness.sweep.backends import BACKENDS, Outcome, Progress, run_local, run_ray
from harness.sweep.expand import PlannedRun, count_grid, expand
from harness.sweep.spec import SweepSpec, spec_from_args
from harness.sweep.store import StateStore, fmt_wall, observe
from harness.sweep.values import DEFAULT_METHOD, SweepError
from runtime.config import RunConfig, from_dict
from runtime.runs import RunDirError, column_name, read_json
from runtime.stops import EXIT_STOPPED


def _table(header: Sequence[str], rows: Sequence[Sequence[Any]], right: Sequence[int] = ()) -> str:
    cells = [[str(c) for c in header]] + [["" if c is None else str(c) for c in r] for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]
    lines = []
    for n, r in enumerate(cells):
        lines.append("  ".join(c.rjust(w) if i in right else c.ljust(w) for i, (c, w) in enumerate(zip(r, widths,
                                                                                                      strict=True)))
                     .rstrip())
        if n == 0:
            lines.append("  ".join("-" * w for w in widths))
    return "\n".join(lines)


def plan_table(runs: Sequence[PlannedRun], store: StateStore) -> str:
    """The ``--dry-run`` listing: id, suite, task, method, variant, agent, seed, steps and current state."""
    rows = [(r.id, r.cfg.suite, r.cfg.task, r.cfg.method,
             column_name(r.cfg.variant, r.cfg.label) or "-", r.cfg.agent.name, r.cfg.seed,
             r.cfg.steps, observe(r, store).state) for r in runs]
    return _table(("id", "suite", "task", "method", "variant", "agent", "seed", "steps", "state"), rows, (6, 7))


def status_table(runs: Sequence[PlannedRun], store: StateStore) -> tuple[str, dict[str, int]]:
    """Summary table (id, run, state, steps, final metric, wall time) and the count of runs per state."""
    rows: list[tuple[Any, ...]] = []
    counts: dict[str, int] = {}
    for r in runs:
        s = observe(r, store)
        counts[s.state] = counts.get(s.state, 0) + 1
        steps = f"{s.steps or 0}/{s.total}" if s.total else (s.steps or "")
        metric = "" if s.final is None else f"{'success' if r.metric == 'success' else 'return'} {s.final:.3f}"
        rows.append((r.id, r.name, s.state, steps, metric, fmt_wall(s.wall_s)))
    table = _table(("id", "run", "state", "steps", "final", "wall"), rows, (3, 5))
    return table, counts


def _stored_runs(store: StateStore) -> list[PlannedRun]:
    """Runs known from state files (for ``--status`` without grid options): their configs from their run dirs."""
    runs = []
    for rid in store.ids():
        st = store.read(rid)
        path = Path(st.get("path") or "")
        cfg_path = path / "config.json" if st.get("path") else None
        cfg = None
        if cfg_path is not None and cfg_path.is_file():
            with contextlib.suppress(RunDirError, ConfigError, OSError):
                cfg = from_dict(read_json(cfg_path))
        if cfg is None:
            manifest_cfg = _manifest_path_of(store, rid)
            if manifest_cfg is not None and (manifest_cfg / "config.json").is_file():
                with contextlib.suppress(RunDirError, ConfigError, OSError):
                    cfg = from_dict(read_json(manifest_cfg / "config.json"))
        if cfg is None:
            continue
        cfg = replace(cfg, out=str(store.root.parent))
        metric = task_registry.SUITES.get(cfg.suite).metric if cfg.suite in task_registry.SUITES else "return"
        with contextlib.suppress(Exception):
            metric = task_registry.get_task(cfg.suite, cfg.task).metric
        runs.append(PlannedRun(rid, cfg, metric))
    return runs


def _manifest_path_of(store: StateStore, rid: str) -> Path | None:
    for m in store.root.glob("sweep-*.json"):
        with contextlib.suppress(RunDirError, OSError, KeyError, TypeError):
            for r in read_json(m)["runs"]:
                if r["id"] == rid:
                    return Path(r["path"])
    return None


def grids_listing() -> str:
    """``--list-grids``: each named grid with its run count (paper budget), source and the methods it still needs."""
    from methods import METHODS

    rows = []
    for name, grid in GRIDS.items():
        missing = [m for m in dict.fromkeys(m for b in grid.blocks for m in b.methods) if m not in METHODS]
        rows.append((name, count_grid(name), grid.source, grid.description
                     + (f" [needs {', '.join(missing)}: not registered yet]" if missing else "")))
    paper = {n: g for n, g in GRIDS.items() if g.in_paper}
    every = SweepSpec(blocks=tuple(b for g in paper.values() for b in g.blocks), names=tuple(paper))
    rows.append((PAPER_GRID, len(expand(every, check_methods=False)), "the paper's grids above",
                 "union; shared runs once"))
    return _table(("grid", "runs", "paper", "what"), rows, (1,))


def _has_grid_options(args: argparse.Namespace) -> bool:
    return any(getattr(args, k, None) is not None for k in ("grid", "spec", "suites", "tasks", "methods", "variants",
                                                            "backbones", "agents", "seeds")) or bool(args.sets)


def add_sweep_arguments(p: argparse.ArgumentParser) -> None:
    """The options of ``harness sweep`` (kept here so cli.py only registers the command)."""
    g = p.add_argument_group("grid (axis flags take comma lists; with --grid/--spec they filter it, --seeds replaces)")
    g.add_argument("--grid", default=None, help=f"named grid(s), comma-separated: {', '.join(GRIDS)}, or "
                   f"{PAPER_GRID} (all); --list-grids shows their run counts")
    g.add_argument("--spec", default=None, help="TOML or JSON grid file (see harness/sweep/specfile.py load_spec)")
    g.add_argument("--suites", default=None, help="suites (default: those of --tasks, else cw10)")
    g.add_argument("--tasks", default=None, help="task names or suite/task (default: every task of the suites)")
    g.add_argument("--methods", default=None, help=f"reward methods (default {DEFAULT_METHOD})")
    g.add_argument("--variants", default=None, help="variants; 'default' is the method itself (default: default)")
    g.add_argument("--backbones", default=None, help="VLM backbones (vlm.backbone; several: an axis of VLM methods)")
    g.add_argument("--agents", default=None, help="agents, e.g. tqc,sac (agent.name; several: an axis)")
    g.add_argument("--seeds", default=None, help="seeds, e.g. 0-4 or 0,2,5 (default 0)")
    g.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=V[,V2...]",
                   help="one value: an override of every run (or a filter of a grid's axis); several (comma, or | "
                   "for tuple and text keys): a grid axis whose values label the run directory (repeatable)")
    g.add_argument("--config", default=None, help="TOML or JSON RunConfig override file for every run")
    g.add_argument("--budget", choices=("paper", "smoke", "custom"), default=None, help="budget of every run")
    g.add_argument("--steps", type=int, default=None, help="environment steps of every run")
    g.add_argument("--out", default=None, help="root of the run directories (default runs)")
    b = p.add_argument_group("execution")
    b.add_argument("--backend", choices=BACKENDS, default="local", help="local worker processes (default) or ray")
    b.add_argument("--workers", type=int, default=None,
                   help="local: runs at a time (default: usable cores // --cpus-per-run); ray local: cluster size")
    b.add_argument("--address", default=None, help="ray: auto (default), host:port, ray://host:port or local")
    b.add_argument("--cpus-per-run", type=int, default=1, help="cores (and threads) per run (default 1)")
    b.add_argument("--gpus-per-run", type=float, default=0.0, help="ray: GPUs per run, fractions share a GPU")
    b.add_argument("--retries", type=int, default=0, help="retries of a failed run (default 0)")
    v = p.add_argument_group("inspection (one of them; they cannot be combined)").add_mutually_exclusive_group()
    v.add_argument("--dry-run", action="store_true", help="print the run list (id, task, method, variant, seed...)")
    v.add_argument("--status", action="store_true", help="print the summary table of the sweep's runs and exit")
    v.add_argument("--list-grids", action="store_true", help="list the named grids with their run counts")


def _example_methods() -> str:
    """The baseline and the first other registered method, for the examples (``<baseline>,<method>``)."""
    from methods import METHODS

    return ",".join(list(dict.fromkeys([DEFAULT_METHOD, *METHODS.names()]))[:2])


SWEEP_EPILOG = f"""examples:
  harness sweep --grid main --dry-run                              # the paper's Tables 1-2, 308 runs
  harness sweep --grid main --methods {_example_methods()} --seeds 0-1 --budget smoke
  harness sweep --tasks window-close,faucet-close --methods {_example_methods()} --backbones synthetic \\
      --seeds 0-1 --steps 20000 --workers 2 --out runs/example
  harness sweep --grid weight --backend ray --address auto --gpus-per-run 0.25 --retries 2
  harness sweep --grid weight --status                             # summary table; rerun to resume
"""


def cmd_sweep(args: argparse.Namespace) -> int:
    """``harness sweep``: list grids, dry-run, status, or run the sweep (complete runs skipped) and summarise."""
    if args.list_grids:
        print(grids_listing())
        return 0
    for name, value, low in (("--workers", args.workers, 1), ("--cpus-per-run", args.cpus_per_run, 1),
                             ("--retries", args.retries, 0)):
        if value is not None and value < low:
            raise SweepError(f"{name} must be >= {low}, got {value}")
    if not (math.isfinite(args.gpus_per_run) and args.gpus_per_run >= 0):
        raise SweepError(f"--gpus-per-run must be a finite number >= 0, got {args.gpus_per_run}")
    if args.backend == "local":  # options of the ray backend would be ignored: refuse them instead
        given = [f"--{n} {v}" for n, v, off in (("address", args.address, None),
                                                 ("gpus-per-run", args.gpus_per_run, 0.0)) if v != off]
        if given:
            raise SweepError(f"{' and '.join(given)}: only the ray backend places runs on a cluster or GPUs; add "
                             "--backend ray, or drop it (local runs use this machine; a run's GPU is vlm.device)")
    args.address = args.address or "auto"
    if args.status and not _has_grid_options(args):
        store = StateStore.for_out(args.out or RunConfig().out)
        runs = _stored_runs(store)
        if not runs:
            raise SweepError(f"no sweep state under {store.root}; give the sweep's grid options to see its runs")
        table, counts = status_table(runs, store)
        print(table)
        print(_counts_line(counts))
        return 0
    spec = spec_from_args(args)
    runs = expand(spec)
    store = StateStore.for_out(spec.out)
    if args.dry_run:
        print(plan_table(runs, store))
        states = [observe(r, store).state for r in runs]
        print(f"{len(runs)} runs in {spec.out} ({states.count('complete')} complete, "
              f"{len(runs) - states.count('complete')} to run); nothing was run (--dry-run)")
        return 0
    if args.status:
        table, counts = status_table(runs, store)
        print(table)
        print(_counts_line(counts))
        return 0
    return run_sweep(runs, spec, store, args)


def _counts_line(counts: dict[str, int]) -> str:
    return f"{sum(counts.values())} runs: " + ", ".join(f"{n} {s}" for s, n in sorted(counts.items()))


def run_sweep(runs: Sequence[PlannedRun], spec: SweepSpec, store: StateStore, args: argparse.Namespace) -> int:
    """Skip complete runs, flag conflicts, run the rest on the chosen backend, then print the summary."""
    store.write_manifest(runs, spec, args.backend)
    progress = Progress(len(runs))
    todo: list[PlannedRun] = []
    skipped = 0
    conflicts: list[tuple[PlannedRun, str]] = []
    locked: list[tuple[PlannedRun, str]] = []
    for r in runs:
        s = observe(r, store)
        if s.state == "complete":
            skipped += 1
            progress.finished += 1
        elif s.state == "conflict":
            conflicts.append((r, s.error or ""))
            progress(r, "conflict", s.error or "")
        elif s.state == "locked":  # another process trains it now: left alone, reported
            locked.append((r, s.error or ""))
            progress(r, "locked", s.error or "")
        else:
            todo.append(r)
    workers = args.workers or max(1, len(os.sched_getaffinity(0)) // args.cpus_per_run)
    n_local = max(1, min(workers, len(todo)))
    where = (f"local, {n_local} worker(s) x {args.cpus_per_run} core(s)" if args.backend == "local"
             else f"ray at {args.address}, {args.cpus_per_run} CPU + {args.gpus_per_run:g} GPU per run")
    busy = f", {len(locked)} trained by another process" if locked else ""
    print(f"sweep: {len(runs)} runs in {spec.out}: {skipped} complete (skipped), {len(conflicts)} conflicting{busy}, "
          f"{len(todo)} to run ({where})", flush=True)
    t0 = time.time()
    outcomes: dict[str, Outcome] = {}
    interrupted = False
    try:
        with _sigterm_as_interrupt():  # a cluster's SIGTERM stops the sweep as Ctrl-C does: workers checkpoint
            outcomes = _run_todo(todo, store, args, workers, progress)
    except KeyboardInterrupt:
        interrupted = True
    table, counts = status_table(runs, store)
    print("\n" + table)
    print(_counts_line(counts) + f"; this session {time.time() - t0:.0f}s wall")
    failed = [(r, outcomes[r.id].error or "") for r in todo if outcomes.get(r.id, Outcome("?")).state == "failed"]
    failed += conflicts
    if failed:
        print(f"\n{len(failed)} run(s) failed:")
        for r, err in failed:
            print(f"  {r.id} {r.name}: {err}\n    log: {store.log_path(r.id)}")
    locked += [(r, outcomes[r.id].error or "") for r in todo if outcomes.get(r.id, Outcome("?")).state == "locked"]
    if locked:
        print(f"\n{len(locked)} run(s) were being trained by another process (left alone; rerun the sweep when "
              "they end):")
        for r, err in locked:
            print(f"  {r.id} {r.name}: {err}")
    if interrupted:
        print("\nstopped: rerun the same command to resume (complete runs are skipped, interrupted ones resume from "
              "their checkpoints)", file=sys.stderr)
        return EXIT_STOPPED
    print(f"\nreport: harness report {spec.out}")
    return 1 if failed or locked else 0


def _run_todo(todo: list[PlannedRun], store: StateStore, args: argparse.Namespace, workers: int,
              progress: Any) -> dict[str, Outcome]:
    """Run the sweep's remaining runs on its backend."""
    if todo and args.backend == "local":
        return run_local(todo, store, workers=min(workers, len(todo)), cpus_per_run=args.cpus_per_run,
                         retries=args.retries, progress=progress)
    if todo:
        return run_ray(todo, store, address=args.address, cpus_per_run=args.cpus_per_run,
                       gpus_per_run=args.gpus_per_run, retries=args.retries, workers=args.workers, progress=progress)
    return {}


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """Within the block SIGTERM raises KeyboardInterrupt in the sweep process, so a preempted sweep stops its
    workers (each writes a checkpoint) instead of dying with them."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)
