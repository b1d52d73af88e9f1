"""Sweeps: a grid of runs stated once, expanded to resolved configs with stable ids, run locally or on Ray.

A benchmark is many runs (19 tasks x 5 methods x 3-5 seeds, plus ablation grids). This package turns a
grid into a list of `PlannedRun` (a resolved `RunConfig` and its id) and runs the ones that are not
complete yet, so a sweep can be killed and rerun at any time: the run directory is the source of truth
(``summary.json`` marks a complete run, checkpoints let an incomplete one resume; see `runtime.training`).

One concern per module, each importing only those above it in this list:

``values``    the values a sweep is stated in: names, seeds, named grids, config values typed (`canonical`),
              `SweepError`
``specfile``  a TOML/JSON grid file (`load_spec`)
``spec``      the grid of a sweep (`SweepSpec`, `Filters`) from named grids (`experiments.GRIDS`, the
              paper's studies as data), a grid file or CLI flags (`spec_from_args`)
``expand``    `expand`: blocks -> `PlannedRun` s with stable ids (`run_id`), labels and collision checks
``store``     the ``<out>/.sweep`` state (`StateStore`) and a run's state now (`observe`)
``workers``   one run inside a worker process or a Ray task (`execute_run`, `worker_env`)
``backends``  local worker processes (`run_local`) and Ray (`run_ray`)
``command``   ``harness sweep``: options, tables, `cmd_sweep`
"""

from __future__ import annotations

from experiments import GRIDS, PAPER_GRID, Block, Grid
from harness.sweep.backends import BACKENDS, Outcome, Progress, core_shares, ray_env, run_local, run_ray
from harness.sweep.command import (
    SWEEP_EPILOG,
    add_sweep_arguments,
    cmd_sweep,
    grids_listing,
    plan_table,
    run_sweep,
    status_table,
)
from harness.sweep.expand import LABEL_ALIASES, PlannedRun, count_grid, expand, label_key, run_id
from harness.sweep.spec import Filters, SweepSpec, restrict, spec_from_args
from harness.sweep.specfile import load_spec
from harness.sweep.store import SWEEP_DIR, RunStatus, StateStore, observe
from harness.sweep.values import SweepError, canonical, grid_names, parse_seeds, split_values
from harness.sweep.workers import execute_run, worker_env

__all__ = [
    "BACKENDS", "GRIDS", "LABEL_ALIASES", "PAPER_GRID", "SWEEP_DIR", "SWEEP_EPILOG", "Block", "Filters", "Grid",
    "Outcome", "PlannedRun", "Progress", "RunStatus", "StateStore", "SweepError", "SweepSpec", "add_sweep_arguments",
    "canonical", "cmd_sweep", "core_shares", "count_grid", "execute_run", "expand", "grid_names", "grids_listing",
    "label_key", "load_spec", "observe", "parse_seeds", "plan_table", "ray_env", "restrict", "run_id", "run_local",
    "run_ray", "run_sweep", "spec_from_args", "split_values", "status_table", "worker_env",
]
