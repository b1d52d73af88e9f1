"""Sweeps: a grid of runs stated once, expanded to resolved configs with stable ids, run locally or on Ray.

A benchmark is many runs (19 tasks x 5 methods x 3-5 seeds, plus ablation grids). This module turns a
grid into a list of `PlannedRun` (a resolved `RunConfig` and its id) and runs the ones that are not
complete yet, so a sweep can be killed and rerun at any time: the run directory is the source of truth
(``summary.json`` marks a complete run, checkpoints let an incomplete one resume; see `harness.training`).

Grids
    A grid is a union of *blocks*; a block is a cartesian product of suites/tasks x methods x variants x
    value axes x seeds. Value axes are config keys with several values: ``--agents`` (``agent.name``),
    ``--backbones`` (``vlm.backbone``) and ``--set key=v1,v2`` (any key). Named grids (``--grid main``,
    `GRIDS`) encode the paper's studies; ``--spec FILE`` reads a TOML/JSON grid (`load_spec`).
    (method, variant) pairs the method does not have are skipped; an axis over a method's own section
    (``mvr.*``, ``vlm_rm.*``, ``roboclip.*``, ``furl.*``) varies only that method, and axes over ``vlm.*``
    and ``render.*`` do not vary the ``task-only`` baseline, so no run is repeated with an unused value.

Ids
    `run_id` is a short SHA-256 of the canonical JSON of the resolved config without ``out`` and ``log.*``
    (they do not change results): the same run has the same id in every grid, process and machine.

Run directories of value axes (why runs never collide)
    The run directory is ``<out>/<suite>/<task>/<method>[/<variant>]/seed<k>``: two runs that differ only
    in an axis value (w = 0.01 vs 0.5, TQC vs SAC, ViCLIP-L vs -B) would share it. An axis value that
    differs from the value the config has without that axis is therefore added to the variant as a label:
    ``<variant or default>+<key>=<value>``, e.g. ``default+w=0.5``, ``views-2+agent=sac``,
    ``default+backbone=viclip-b`` (aliases in `LABEL_ALIASES`; other keys keep their dotted name). The label
    is descriptive only: the config values make the difference, `harness.runs.base_variant` strips the label
    so methods see their own variant, and reports group each label as its own column. The axis value equal
    to the base (w = 0.1, TQC) keeps the plain directory, so it is the same run, with the same id, as the
    main grid's. An axis flag with one value (``--backbones synthetic``, ``--set mvr.weight=0.5``) is a plain
    override, exactly like ``harness run --backbone synthetic``: same config, same id, same directory (with a
    named grid that sweeps that key it filters the axis instead, and the labels stay). A sweep whose expansion
    still maps two ids to one directory fails before running anything; a directory that holds a different
    config (e.g. an earlier sweep's, with another fixed override) is reported as a ``conflict``.

Backends
    ``local`` (default): one fresh worker process per run (spawn), at most ``--workers`` at a time, each
    pinned with ``sched_setaffinity`` to its share of this machine's cores and single-threaded (XLA, OpenMP,
    MKL), so two runs use two cores; a worker dies with the sweep process. ``ray``: each run is a Ray task
    with ``--cpus-per-run`` CPUs and ``--gpus-per-run`` (fractional) GPUs on the cluster at ``--address``;
    the out directory must be on a path every node shares. Both retry a failed run ``--retries`` times.

State
    ``<out>/.sweep/runs/<id>.json`` records each run's state (queued, running, complete, failed,
    interrupted) with host, pid, cores, times and the final metric, written atomically;
    ``<out>/.sweep/logs/<id>.log`` holds the run's output; ``<out>/.sweep/sweep-<hash>.json`` is the
    manifest of a sweep. ``harness sweep --status`` prints the summary table from these and the run dirs.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import hashlib
import itertools
import json
import os
import re
import signal
import socket
import sys
import threading
import time
import tomllib
import traceback
import types
import typing
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any, get_args, get_origin

from harness.config import (
    ConfigError,
    RunConfig,
    flatten,
    from_dict,
    iter_keys,
    parse_set_args,
    parse_value,
    resolve_config,
    to_dict,
)
from harness.runs import (
    NON_IDENTITY_KEYS,
    RunDir,
    RunDirError,
    atomic_write_json,
    latest_checkpoint,
    read_json,
    run_dir,
)

SWEEP_DIR = ".sweep"
"""Folder under ``--out`` with the sweep's manifests, per-run state files, logs and locks."""
LABEL_SEP = "+"
"""Separates a variant from its axis labels in a run directory name (see the module docstring)."""
LABEL_ALIASES = {"agent.name": "agent", "vlm.backbone": "backbone", "mvr.weight": "w"}
"""Short names of the most swept keys in variant labels."""
SHARED_VLM_SECTIONS = ("vlm", "render")
"""Config sections every VLM method reads and the task-only baseline never does."""
DEFAULT_TOKENS = ("default", "none", "null", "")
"""Spellings of 'no variant' / 'the method's default backbone' in ``--variants`` and ``--backbones``."""
BACKENDS = ("local", "ray")
RAY_EXTRA = "ray[default]>=2.9"
"""The optional dependency of the Ray backend (``pip install 'mvr-harness[ray]'``)."""
FINAL_STATES = ("complete", "failed", "interrupted", "conflict")
IDENTITY_FLAGS = {"suite": "--suites", "task": "--tasks", "method": "--methods", "variant": "--variants",
                  "seed": "--seeds", "out": "--out"}
"""Keys that place a run (its directory); they have their own flags, never ``--set``."""


class SweepError(ValueError):
    """A bad grid or sweep option; the message names the bad value and the valid choices."""


# ----------------------------------------------------------------------------------------------
# Grid specification
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Block:
    """One cartesian product of runs: (suite, task) x method x variant x axis values x seed.

    ``tasks`` empty means every task of each suite; a task may be written ``suite/task``. ``variants``
    holds None for the method itself. ``axes`` are (dotted config key, values) pairs.
    """

    suites: tuple[str, ...] = ("cw10",)
    tasks: tuple[str, ...] = ()
    methods: tuple[str, ...] = ("task-only",)
    variants: tuple[str | None, ...] = (None,)
    axes: tuple[tuple[str, tuple[Any, ...]], ...] = ()
    seeds: tuple[int, ...] = (0,)


@dataclass(frozen=True)
class Grid:
    """A named grid: its blocks, a description and the paper table or figure it reproduces (``--list-grids``)."""

    name: str
    description: str
    blocks: tuple[Block, ...]
    source: str = ""


HUMANOID_SEEDS = (0, 1, 2)
"""The paper reports HumanoidBench means over three seeds."""
CW10_SEEDS = (0, 1, 2, 3, 4)
"""... and MetaWorld success rates over five seeds."""
ABLATION_TASKS = ("stand", "run", "slide", "sit_hard")
"""The four humanoid tasks of the paper's ablation tables (Stand, Run, Slide, Sit_Hard); the ablation figures
(components, views, w) do not list theirs, and these are assumed (the text discusses Stand, Run, Slide, Sit_Hard)."""
MAIN_METHODS = ("mvr", "task-only", "vlm-rm", "roboclip")
"""Methods run for Tables 1-2 (DreamerV3 is a published reference row, not a run)."""


def _abl(methods: Sequence[str] = ("mvr",), variants: Sequence[str | None] = (None,),
         axes: tuple[tuple[str, tuple[Any, ...]], ...] = ()) -> Block:
    return Block(suites=("humanoid",), tasks=ABLATION_TASKS, methods=tuple(methods), variants=tuple(variants),
                 axes=axes, seeds=HUMANOID_SEEDS)


def _main_blocks(methods: Sequence[str]) -> tuple[Block, ...]:
    return (Block(suites=("humanoid",), methods=tuple(methods), seeds=HUMANOID_SEEDS),
            Block(suites=("cw10",), methods=tuple(methods), seeds=CW10_SEEDS))


def _cw10(methods: Sequence[str], variants: Sequence[str | None]) -> Block:
    return Block(suites=("cw10",), methods=tuple(methods), variants=tuple(variants), seeds=CW10_SEEDS)


GRIDS: dict[str, Grid] = {g.name: g for g in (
    Grid("main", "Tables 1-2: MVR, TQC (task-only), VLM-RM, RoboCLIP on 9 humanoid (3 seeds) and 10 CW10 tasks "
         "(5 seeds)", _main_blocks(MAIN_METHODS), "Table 1 (Performance), Table 2 (tab:metaworld_results)"),
    Grid("components", "MVR and its variants w/o reg, w/o reference, direct, MVR-CLIP",
         (_abl(variants=(None, "no-reg", "no-reference", "direct", "clip")),), "fig:ablation"),
    Grid("views", "MVR with 1-4 views", (_abl(variants=(None, "views-1", "views-2", "views-3", "views-4")),),
         "fig:views"),
    Grid("fixed-view", "One fixed view (0, 90, 180, 270 degrees) against random views (MVR)",
         (_abl(variants=(None, "view-0", "view-90", "view-180", "view-270")),), "tab:multiview_comparison"),
    Grid("pooling", "Temporal mean (MVR) against attention pooling", (_abl(variants=(None, "attention")),),
         "tab:attention_pooling"),
    Grid("backbone", "TQC and MVR with ViCLIP-L (default), ViCLIP-B and S3D",
         (_abl(("task-only",)), _abl(axes=(("vlm.backbone", (None, "viclip-b", "s3d-howto100m")),))),
         "tab:vlm_comparison, tab:vlm_backbone"),
    Grid("weight", "MVR with w in {0.01, 0.1, 0.5}", (_abl(axes=(("mvr.weight", (0.01, 0.1, 0.5)),)),),
         "fig:hyperablation2"),
    Grid("algorithms", "TQC and SAC, with and without MVR", (_abl(("task-only", "mvr"),
                                                                  axes=(("agent.name", ("tqc", "sac")),)),),
         "tab:mvr_sac_tqc_comparison_booktabs"),
    Grid("all-view", "TQC, MVR-ALL (four views per rollout) and MVR",
         (_abl(("task-only",)), _abl(variants=(None, "all-view"))), "tab:mvr_all_views_appendix"),
    Grid("reward-components", "Only r_VLM, full MVR and only r_task (TQC)",
         (_abl(("task-only",)), _abl(variants=(None, "vlm-only"))), "tab:rvlm_only"),
    Grid("hand-camera", "CW10: TQC, MVR and MVR-HandCamera (5 seeds)",
         (_cw10(("task-only",), (None,)), _cw10(("mvr",), (None, "hand-camera"))), "tab:metaworld_wrist_camera"),
    Grid("sparse", "CW10: TQC-Dense, MVR-Dense and MVR-Sparse (5 seeds)",
         (_cw10(("task-only",), (None,)), _cw10(("mvr",), (None, "sparse"))), "tab:metaworld_sparse"),
    Grid("furl", "MVR against FuRL on the 9 humanoid tasks (3 seeds)",
         (Block(suites=("humanoid",), methods=("mvr", "furl"), seeds=HUMANOID_SEEDS),),
         "tab:performance_furl_humanoid"),
)}
"""The paper's studies by name. ``--grid paper`` is their union (shared runs, e.g. MVR's, run once)."""
PAPER_GRID = "paper"


def parse_seeds(text: str) -> tuple[int, ...]:
    """``"0-4"`` -> (0, 1, 2, 3, 4); ``"0,2,5-6"`` -> (0, 2, 5, 6); bad text fails naming it."""
    seeds: list[int] = []
    for part in str(text).replace(" ", "").split(","):
        if not part:
            continue
        lo, sep, hi = part.partition("-")
        try:
            if sep:
                a, b = int(lo), int(hi)
                if b < a:
                    raise ValueError
                seeds.extend(range(a, b + 1))
            else:
                seeds.append(int(part))
        except ValueError:
            raise SweepError(f"--seeds {text!r}: expected seeds like 0-4 or 0,2,5-6; {part!r} is not valid") from None
    if not seeds or min(seeds) < 0:
        raise SweepError(f"--seeds {text!r}: expected non-negative seeds like 0-4 or 0,2,5-6")
    return tuple(dict.fromkeys(seeds))


def _names(text: str | Sequence[str] | None) -> tuple[str, ...] | None:
    if text is None:
        return None
    items = text.split(",") if isinstance(text, str) else [str(x) for x in text]
    return tuple(s.strip() for s in items if s.strip())


def _none_token(value: Any) -> Any:
    return None if value is None or (isinstance(value, str) and value.strip().lower() in DEFAULT_TOKENS) else value


@functools.cache
def _key_types() -> dict[str, Any]:
    return {k: t for k, t, _, _ in iter_keys(RunConfig)}


def _key_type(key: str) -> Any:
    types_ = _key_types()
    if key not in types_:
        from difflib import get_close_matches

        near = get_close_matches(key, list(types_), n=3)
        hint = f" Did you mean: {', '.join(near)}?" if near else " Run `harness config` to list every key."
        raise SweepError(f"unknown config key {key!r}.{hint}")
    return types_[key]


def _holds_commas(typ: Any) -> bool:
    """True for keys whose single value may contain commas (tuples like net_arch, free strings)."""
    if get_origin(typ) in (typing.Union, types.UnionType):
        return _holds_commas(next(a for a in get_args(typ) if a is not type(None)))
    return get_origin(typ) is tuple or typ is str


def split_values(key: str, raw: str) -> list[str]:
    """The values of ``--set key=raw``: split on ``|`` always, and on ``,`` unless the key's type holds commas.

    ``mvr.weight=0.01,0.1,0.5`` is three values; ``agent.net_arch=32,32`` is one (a tuple), and
    ``agent.net_arch=64,64|256,256`` two.
    """
    if "|" in raw:
        return [v.strip() for v in raw.split("|")]
    if _holds_commas(_key_type(key)):
        return [raw.strip()]
    return [v.strip() for v in raw.split(",")]


def canonical(key: str, raw: Any) -> Any:
    """A value parsed to its config type (so ``0.50`` and ``0.5`` are one value); errors name key and type."""
    typ = _key_type(key)
    if get_origin(typ) in (typing.Union, types.UnionType):
        raw = _none_token(raw)
    try:
        return parse_value(key, typ, raw)
    except ConfigError as err:
        raise SweepError(str(err)) from None


def _label(key: str, value: Any) -> str:
    if value is None:
        text = "none"
    elif isinstance(value, bool):
        text = str(value).lower()
    elif isinstance(value, float):
        text = f"{value:g}"
    elif isinstance(value, tuple):
        text = "-".join(map(str, value))
    else:
        text = str(value)
    return re.sub(r"[^A-Za-z0-9._=,@-]+", "-", f"{LABEL_ALIASES.get(key, key)}={text}")


def _get(cfg: Any, key: str) -> Any:
    for part in key.split("."):
        cfg = getattr(cfg, part)
    return cfg


@dataclass
class SweepSpec:
    """A whole sweep: its blocks, overrides shared by every run, an optional RunConfig file and the grid names."""

    blocks: tuple[Block, ...]
    overrides: dict[str, Any] = field(default_factory=dict)
    """Fixed dotted overrides of every run (budget, steps, out, single-valued ``--set``)."""
    config_file: str | None = None
    names: tuple[str, ...] = ()
    block_sets: tuple[dict[str, Any], ...] = ()
    """Per-block fixed overrides (from a spec file's ``[[block]]`` ``set`` tables), parallel to ``blocks``."""

    @property
    def out(self) -> Path:
        """The runs' root (from ``--out``, the spec file or the RunConfig file): the sweep state lives below it."""
        try:
            return Path(resolve_config(self.overrides, self.config_file).out)
        except ConfigError as err:
            raise SweepError(str(err)) from None


@dataclass
class Filters:
    """CLI flags applied to named or file grids: they narrow suites/tasks/methods/variants, replace seeds, and
    filter, add or fix value axes (`restrict`)."""

    suites: tuple[str, ...] | None = None
    tasks: tuple[str, ...] | None = None
    methods: tuple[str, ...] | None = None
    variants: tuple[str | None, ...] | None = None
    seeds: tuple[int, ...] | None = None
    axes: dict[str, tuple[Any, ...]] = field(default_factory=dict)


def grid_names(text: str | Sequence[str] | None) -> tuple[str, ...]:
    """Named grids from ``--grid a,b`` (``paper``: all of them); unknown names fail listing the grids."""
    names = _names(text) or ()
    out: list[str] = []
    for n in names:
        if n == PAPER_GRID:
            out.extend(GRIDS)
        elif n in GRIDS:
            out.append(n)
        else:
            raise SweepError(f"unknown grid {n!r}; named grids: {', '.join([*GRIDS, PAPER_GRID])} "
                             "(harness sweep --list-grids shows them with their run counts)")
    return tuple(dict.fromkeys(out))


def _variant_tokens(items: Iterable[str | None]) -> tuple[str | None, ...]:
    return tuple(dict.fromkeys(_none_token(v) for v in items))


def restrict(block: Block, f: Filters) -> tuple[Block, dict[str, Any]] | None:
    """``block`` narrowed by CLI filters and the fixed overrides they add to it; None when nothing is left.

    An axis flag over a key the block sweeps filters that axis (its runs keep their labels); over a key the
    block does not sweep it adds an axis when it has several values, else it is a plain override.
    """
    import tasks as task_registry

    suites = tuple(s for s in block.suites if f.suites is None or s in f.suites)
    if not suites:
        return None
    task_names = block.tasks
    if f.tasks is not None:
        if not task_names:
            task_names = tuple(f"{s}/{t.name}" for s in suites for t in task_registry.suite_tasks(s))
        wanted = set(f.tasks)
        task_names = tuple(t for t in task_names if t in wanted or t.rsplit("/", 1)[-1] in wanted)
        if not task_names:
            return None
    methods = tuple(m for m in block.methods if f.methods is None or m in f.methods)
    variants = tuple(v for v in block.variants if f.variants is None or v in f.variants)
    if not methods or not variants:
        return None
    axes = dict(block.axes)
    fixed: dict[str, Any] = {}
    for key, values in f.axes.items():
        if key in axes:
            axes[key] = tuple(v for v in axes[key] if v in values)
            if not axes[key]:
                return None
        elif len(values) > 1:
            axes[key] = values
        else:
            fixed[key] = values[0]
    return replace(block, suites=suites, tasks=task_names, methods=methods, variants=variants,
                   axes=tuple(axes.items()), seeds=f.seeds or block.seeds), fixed


def _canonical_block(block: Block) -> Block:
    return replace(block, variants=_variant_tokens(block.variants),
                   axes=tuple((k, tuple(dict.fromkeys(canonical(k, v) for v in vals))) for k, vals in block.axes))


SPEC_BLOCK_KEYS = ("suites", "tasks", "methods", "variants", "agents", "backbones", "seeds", "set", "values")
SPEC_KEYS = ("grid", "block", "budget", "steps", "out", "config", *SPEC_BLOCK_KEYS)


def _block_from_mapping(data: dict[str, Any], where: str) -> tuple[Block, dict[str, Any]]:
    unknown = sorted(set(data) - set(SPEC_BLOCK_KEYS))
    if unknown:
        raise SweepError(f"{where}: unknown key(s) {', '.join(unknown)}; valid: {', '.join(SPEC_BLOCK_KEYS)}")
    seeds = data.get("seeds", (0,))
    seeds = parse_seeds(seeds) if isinstance(seeds, str) else parse_seeds(",".join(map(str, seeds)))
    axes: dict[str, tuple[Any, ...]] = {}
    if "agents" in data:
        axes["agent.name"] = tuple(_names(data["agents"]) or ())
    if "backbones" in data:
        axes["vlm.backbone"] = tuple(_none_token(b) for b in (_names(data["backbones"]) or ()))
    for key, values in flatten(data.get("values", {})).items():
        axes[key] = tuple(values) if isinstance(values, list) else tuple(split_values(key, str(values)))
    tasks = tuple(_names(data.get("tasks")) or ())
    suites = tuple(_names(data.get("suites")) or ()) or _suites_of(tasks)
    block = Block(suites=suites, tasks=tasks, methods=tuple(_names(data.get("methods")) or ("task-only",)),
                  variants=_variant_tokens(_names(data.get("variants")) or (None,)),
                  axes=tuple((k, v) for k, v in axes.items() if len(v) > 1), seeds=seeds)
    return block, {**flatten(data.get("set", {})), **{k: v[0] for k, v in axes.items() if len(v) == 1}}


def load_spec(path: str | Path) -> tuple[tuple[str, ...], list[Block], list[dict[str, Any]], dict[str, Any],
                                         str | None]:
    """Read a TOML or JSON grid: (named grids, blocks, per-block sets, shared overrides, RunConfig file).

    Top level: ``grid`` (named grids), ``budget``, ``steps``, ``out``, ``config`` (a RunConfig override file,
    relative to this one), ``set`` (overrides of every run), ``values`` (value axes of every block), and
    either the block keys (``suites tasks methods variants agents backbones seeds set values``) for one block
    or ``[[block]]`` tables, each with those keys.
    """
    p = Path(path)
    if not p.is_file():
        raise SweepError(f"grid spec {str(p)!r} does not exist")
    try:
        data = json.loads(p.read_text()) if p.suffix == ".json" else tomllib.loads(p.read_text())
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as err:
        kind = "JSON" if p.suffix == ".json" else "TOML"
        raise SweepError(f"grid spec {str(p)!r} is not valid {kind}: {err}") from None
    unknown = sorted(set(data) - set(SPEC_KEYS))
    if unknown:
        raise SweepError(f"grid spec {p}: unknown key(s) {', '.join(unknown)}; valid: {', '.join(SPEC_KEYS)}")
    names = grid_names(data.get("grid"))
    shared = {k: data[k] for k in ("budget", "steps", "out") if k in data}
    shared.update(flatten(data.get("set", {})))
    config_file = str(p.parent / data["config"]) if data.get("config") else None
    axis_keys = [k for k in SPEC_BLOCK_KEYS if k in data and k not in ("set", "values")]
    blocks: list[Block] = []
    sets: list[dict[str, Any]] = []
    if "block" in data:
        if axis_keys:
            raise SweepError(f"grid spec {p}: put {', '.join(axis_keys)} inside the [[block]] tables or at the top "
                             "level, not both")
        for i, b in enumerate(data["block"]):
            block, bset = _block_from_mapping(b, f"grid spec {p}, block {i + 1}")
            blocks.append(block)
            sets.append(bset)
    elif axis_keys:
        block, _ = _block_from_mapping({k: data[k] for k in axis_keys}, f"grid spec {p}")
        blocks.append(block)
        sets.append({})
    if not blocks and not names:
        raise SweepError(f"grid spec {p} defines no runs: give `grid = [...]`, block keys or [[block]] tables")
    global_axes = {k: (tuple(v) if isinstance(v, list) else tuple(split_values(k, str(v))))
                   for k, v in flatten(data.get("values", {})).items()}
    shared.update({k: v[0] for k, v in global_axes.items() if len(v) == 1})
    global_axes = {k: v for k, v in global_axes.items() if len(v) > 1}
    if global_axes:
        blocks = [replace(b, axes=tuple({**dict(b.axes), **global_axes}.items())) for b in blocks]
    return names, blocks, sets, shared, config_file


def _suites_of(task_names: Sequence[str]) -> tuple[str, ...]:
    """The suites that hold the given task names (``suite/task`` names their suite); unknown tasks fail."""
    import tasks as task_registry

    if not task_names:
        return ("cw10",)
    suites: list[str] = []
    for name in task_names:
        if "/" in name:
            suites.append(name.split("/", 1)[0])
            continue
        found = [s for s in task_registry.SUITES.names() if any(t.name == name for t in task_registry.suite_tasks(s))]
        if not found:
            every = [t.key for s in task_registry.SUITES.names() for t in task_registry.suite_tasks(s)]
            raise SweepError(f"unknown task {name!r}; valid tasks: {', '.join(every)}")
        suites.extend(found)
    return tuple(dict.fromkeys(suites))


def spec_from_args(args: argparse.Namespace) -> SweepSpec:
    """Build the sweep from ``harness sweep`` options (named grids, a spec file and the axis flags)."""
    names = grid_names(args.grid)
    blocks: list[Block] = []
    block_sets: list[dict[str, Any]] = []
    shared: dict[str, Any] = {}
    config_file = args.config
    if args.spec:
        file_names, file_blocks, file_sets, file_shared, file_config = load_spec(args.spec)
        names = tuple(dict.fromkeys([*names, *file_names]))
        blocks += file_blocks
        block_sets += file_sets
        shared.update(file_shared)
        config_file = config_file or file_config
    for n in names:
        blocks += GRIDS[n].blocks
        block_sets += [{} for _ in GRIDS[n].blocks]
    axes: dict[str, tuple[Any, ...]] = {}  # axis flags: several values sweep, one value overrides (or filters)
    if args.agents is not None:
        axes["agent.name"] = _names(args.agents) or ()
    if args.backbones is not None:
        axes["vlm.backbone"] = tuple(_none_token(b) for b in (_names(args.backbones) or ()))
    for key, raw in parse_set_args(args.sets).items():
        if key in IDENTITY_FLAGS:
            raise SweepError(f"--set {key}=...: {key} is part of a run's identity; use {IDENTITY_FLAGS[key]} instead")
        axes[key] = tuple(split_values(key, raw))
    for key, values in axes.items():
        if not values:
            raise SweepError(f"{key}: no values given")
    seeds = parse_seeds(args.seeds) if args.seeds is not None else None
    variants = _variant_tokens(_names(args.variants)) if args.variants is not None else None
    if blocks:
        f = Filters(suites=_names(args.suites), tasks=_names(args.tasks), methods=_names(args.methods),
                    variants=variants, seeds=seeds,
                    axes={k: tuple(dict.fromkeys(canonical(k, v) for v in vals)) for k, vals in axes.items()})
        kept = [(r[0], {**s, **r[1]}) for b, s in zip(blocks, block_sets, strict=True)
                if (r := restrict(_canonical_block(b), f)) is not None]
        if not kept:
            what = ", ".join(names) or str(args.spec)
            raise SweepError(f"the filters (--suites/--tasks/--methods/--variants/--agents/--backbones/--set) leave no "
                             f"runs in {what}")
        blocks, block_sets = [b for b, _ in kept], [s for _, s in kept]
    else:
        tasks_ = _names(args.tasks) or ()
        suites = _names(args.suites) or _suites_of(tasks_)
        blocks = [Block(suites=suites, tasks=tasks_, methods=_names(args.methods) or ("task-only",),
                        variants=variants or (None,), axes=tuple((k, v) for k, v in axes.items() if len(v) > 1),
                        seeds=seeds or (0,))]
        block_sets = [{k: v[0] for k, v in axes.items() if len(v) == 1}]
    for name, key in (("budget", "budget"), ("steps", "steps"), ("out", "out")):
        if getattr(args, name, None) is not None:
            shared[key] = getattr(args, name)
    return SweepSpec(blocks=tuple(blocks), overrides=shared, config_file=config_file, names=names,
                     block_sets=tuple(block_sets))


# ----------------------------------------------------------------------------------------------
# Expansion
# ----------------------------------------------------------------------------------------------


def run_id(cfg: RunConfig) -> str:
    """Stable id of a run: 10 hex digits of SHA-256 over the canonical JSON of the config minus out and log.*."""
    flat = {k: v for k, v in flatten(to_dict(cfg)).items()
            if not any(k == p or k.startswith(p) for p in NON_IDENTITY_KEYS)}
    blob = json.dumps(flat, sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:10]


@dataclass(frozen=True)
class PlannedRun:
    """One run of a sweep: its id, its resolved config and the task's headline metric."""

    id: str
    cfg: RunConfig
    metric: str = "success"

    @property
    def path(self) -> Path:
        return run_dir(self.cfg)

    @property
    def name(self) -> str:
        """``suite/task/method[/variant]/seed<k>``: the run directory below ``out``."""
        return str(self.path.relative_to(self.cfg.out))


def _round_steps(cfg: RunConfig) -> RunConfig:
    """Round ``steps`` up to whole agent rollouts as `harness.training.train` does, so the id and the stored
    ``config.json`` describe the same run."""
    try:
        from harness.agents import rollout_transitions

        unit = rollout_transitions(cfg)
    except ImportError:
        unit = cfg.agent.train_every
    if cfg.steps is not None and cfg.steps % unit:
        cfg = replace(cfg, steps=-(-cfg.steps // unit) * unit)
    return cfg


def _missing_methods(blocks: Iterable[Block]) -> list[str]:
    from methods import METHODS

    return list(dict.fromkeys(m for b in blocks for m in b.methods if m not in METHODS))


def _block_tasks(block: Block) -> list[tuple[str, str]]:
    import tasks as task_registry
    from harness.registry import UnknownNameError

    out: list[tuple[str, str]] = []
    for suite in block.suites:
        try:
            names = [t.name for t in task_registry.suite_tasks(suite)]
        except UnknownNameError as err:
            raise SweepError(str(err)) from None
        if not block.tasks:
            out += [(suite, t) for t in names]
            continue
        for entry in block.tasks:
            s, _, t = entry.rpartition("/")
            if (not s or s == suite) and t in names:
                out.append((suite, t))
    if block.tasks:
        found = {t for _, t in out} | {f"{s}/{t}" for s, t in out}
        bad = [t for t in block.tasks if t not in found]
        if bad:
            valid = [f"{s}/{t.name}" for s in block.suites for t in task_registry.suite_tasks(s)]
            raise SweepError(f"task(s) {', '.join(bad)} not in suite(s) {', '.join(block.suites)}; "
                             f"valid tasks: {', '.join(valid)}")
    return list(dict.fromkeys(out))


def _method_sections() -> set[str]:
    """RunConfig sections named after a reward method (``mvr``, ``vlm_rm``, ``roboclip``, ``furl``)."""
    from methods import METHODS

    names = {m.replace("-", "_") for m in (*METHODS.names(), *MAIN_METHODS, "furl")}
    return {f.name for f in fields(RunConfig) if f.name in names}


def _axis_applies(method: str, key: str) -> bool:
    """Whether an axis over ``key`` can change ``method``'s runs (else the method keeps the base value)."""
    section = key.split(".", 1)[0] if "." in key else ""
    if section in _method_sections():
        return section == method.replace("-", "_")
    return not (method == "task-only" and section in SHARED_VLM_SECTIONS)


def _variant_applies(method: str, variant: str | None) -> bool:
    from methods import VARIANTS

    return variant is None or variant in VARIANTS.get(method, ())


def expand(spec: SweepSpec, check_methods: bool = True) -> list[PlannedRun]:
    """Every run of the sweep, resolved and validated, in grid order, each id once.

    Fails (SweepError) on unknown names, variants no method of a block has, methods not registered (when
    ``check_methods``; counting grids passes False) and two ids that would share a run directory.
    """
    import tasks as task_registry
    from methods import METHODS, VARIANTS

    if check_methods:
        missing = _missing_methods(spec.blocks)
        if missing:
            where = f"grid {', '.join(spec.names)} uses" if spec.names else "the sweep uses"
            have = [m for m in METHODS.names()]
            raise SweepError(f"{where} method(s) not registered (yet): {', '.join(missing)}; registered methods: "
                             f"{', '.join(have)}. Restrict it with --methods {','.join(have)} or add those methods.")
    runs: dict[str, PlannedRun] = {}
    sets = spec.block_sets or tuple({} for _ in spec.blocks)
    for raw_block, block_set in zip(spec.blocks, sets, strict=True):
        block = _canonical_block(raw_block)
        base_over = {**spec.overrides, **block_set}
        try:
            base = resolve_config(base_over, spec.config_file)
        except ConfigError as err:
            raise SweepError(str(err)) from None
        base_values = {k: _get(base, k) for k, _ in block.axes}
        for v in block.variants:
            if v is not None and not any(_variant_applies(m, v) for m in block.methods):
                valid = "; ".join(f"{m}: {', '.join(VARIANTS.get(m, ())) or '(none)'}" for m in block.methods)
                raise SweepError(f"variant {v!r} belongs to none of the methods {', '.join(block.methods)}; "
                                 f"their variants are {valid} (default: the method itself)")
        for suite, task in _block_tasks(block):
            task_spec = task_registry.get_task(suite, task)
            for method in block.methods:
                for variant in block.variants:
                    if not _variant_applies(method, variant):
                        continue
                    axes = [[(k, v) for v in (vals if _axis_applies(method, k) else (base_values[k],))]
                            for k, vals in block.axes]
                    for combo in itertools.product(*axes):
                        labels = [_label(k, v) for k, v in combo if v != base_values[k]]
                        name = LABEL_SEP.join([variant or "default", *labels]) if labels else variant
                        for seed in block.seeds:
                            over = {**base_over, **dict(combo), "suite": suite, "task": task, "method": method,
                                    "variant": name, "seed": seed}
                            try:
                                cfg = resolve_config(over, spec.config_file, paper_budget=task_spec.paper_budget)
                            except ConfigError as err:
                                raise SweepError(f"{suite}/{task} {method} seed {seed}: {err}") from None
                            cfg = _round_steps(cfg)
                            rid = run_id(cfg)
                            runs.setdefault(rid, PlannedRun(rid, cfg, task_spec.metric))
    _check_collisions(list(runs.values()))
    return list(runs.values())


def _check_collisions(runs: Sequence[PlannedRun]) -> None:
    seen: dict[Path, PlannedRun] = {}
    for r in runs:
        other = seen.setdefault(r.path, r)
        if other is not r:
            a, b = flatten(to_dict(other.cfg)), flatten(to_dict(r.cfg))
            diff = [f"{k}: {a.get(k)!r} vs {b.get(k)!r}" for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)]
            raise SweepError(f"runs {other.id} and {r.id} would share the run directory {r.path} (they differ in "
                             f"{'; '.join(diff[:5])}). Make the differing key a grid axis (--set KEY=V1,V2) so it is "
                             "labelled in the variant, or sweep into another --out.")


def count_grid(name: str) -> int:
    """Runs of a named grid with the paper's budget (methods need not be registered)."""
    grid = GRIDS[name]
    return len(expand(SweepSpec(blocks=grid.blocks, names=(name,)), check_methods=False))


# ----------------------------------------------------------------------------------------------
# State: per-run state files, manifests, logs, locks
# ----------------------------------------------------------------------------------------------


class StateStore:
    """The ``<out>/.sweep`` folder: one atomic JSON state file and one log per run id, manifests and locks."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root).absolute()

    @classmethod
    def for_out(cls, out: str | Path) -> StateStore:
        return cls(Path(out) / SWEEP_DIR)

    def state_path(self, run_id_: str) -> Path:
        return self.root / "runs" / f"{run_id_}.json"

    def log_path(self, run_id_: str) -> Path:
        return self.root / "logs" / f"{run_id_}.log"

    def lock_path(self, path: Path) -> Path:
        return self.root / "locks" / (hashlib.sha1(str(Path(path).absolute()).encode()).hexdigest()[:16] + ".lock")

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


def _this_host() -> str:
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
    """complete, running, queued, partial (resumable checkpoint), pending, failed, interrupted or conflict."""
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
            return int(read_json(ckpt / "state.json")["step"])
    with contextlib.suppress(OSError, ValueError, KeyError):
        rows = rd.read_eval()
        if rows:
            return int(rows[-1]["step"])
    return None


def _metric_value(final: dict[str, Any] | None, metric: str) -> float | None:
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
                                 _metric_value(summary.get("final"), run.metric), summary.get("wall_time_s"))
        except RunDirError as err:
            return RunStatus("conflict", total=total, error=str(err))
    steps = _progress_steps(rd)
    state = st.get("state")
    where = f"{st.get('host', '')}:{st.get('pid', '')}" if st.get("pid") else ""
    if state in ("running", "queued"):
        local = st.get("host") in (None, _this_host())
        pid = st.get("pid") if state == "running" else st.get("driver_pid")
        if local and pid is not None and not _pid_alive(pid):
            state = "interrupted"
    elif state not in ("failed", "interrupted"):
        state = "partial" if steps else "pending"
    return RunStatus(state, steps, total, None, st.get("wall_s"), st.get("error"), where)


# ----------------------------------------------------------------------------------------------
# Executing one run (inside a worker process or a Ray task)
# ----------------------------------------------------------------------------------------------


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


@contextlib.contextmanager
def _run_lock(store: StateStore, path: Path) -> Iterator[None]:
    """An exclusive lock per run directory, so two sweeps (or a stray worker) never train one run at once."""
    import fcntl

    lock = store.lock_path(path)
    lock.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(lock, os.O_CREAT | os.O_RDWR, 0o666)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise RunDirError(f"{path} is being trained by another process right now (lock {lock})") from None
        except OSError:  # a filesystem without locks (some network mounts): go on unlocked
            pass
        yield
    finally:
        os.close(fd)


def execute_run(payload: dict[str, Any]) -> dict[str, Any]:
    """Train one planned run (the body of a local worker and of a Ray task) and record its state.

    ``payload``: ``id``, ``config`` (`to_dict` of the RunConfig, ``out`` absolute), ``state_root``,
    ``attempt``, ``cores``. Output goes to the run's log; the state file says running, then complete
    (with steps, final metrics and wall time) or failed (with the error).
    """
    store = StateStore(payload["state_root"])
    rid = payload["id"]
    cfg = from_dict(payload["config"])
    t0 = time.time()
    log_path = store.log_path(rid)
    with _redirect_output(log_path):
        print(f"=== {time.strftime('%Y-%m-%d %H:%M:%S')} run {rid} attempt {payload.get('attempt', 1)} "
              f"on {_this_host()} pid {os.getpid()} cores {payload.get('cores')}", flush=True)
        store.update(rid, state="running", host=_this_host(), pid=os.getpid(), cores=payload.get("cores"),
                     attempt=payload.get("attempt", 1), started=t0, ended=None, error=None, log=str(log_path))
        try:
            from harness.training import train

            with _run_lock(store, run_dir(cfg)):
                result = train(cfg, log=lambda *a: print(*a, flush=True))
        except KeyboardInterrupt:
            store.update(rid, state="interrupted", ended=time.time(), wall_s=round(time.time() - t0, 1))
            raise
        except BaseException as err:
            traceback.print_exc()
            store.update(rid, state="failed", error=f"{type(err).__name__}: {err}".strip()[:2000],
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


def _local_child(payload: dict[str, Any]) -> None:
    """Entry point of a local worker process: follow the parent, pin to the cores, run, exit 0/1."""
    _die_with_parent(payload["parent_pid"])
    if payload.get("cores"):
        os.sched_setaffinity(0, payload["cores"])
    try:
        execute_run(payload)
    except KeyboardInterrupt:
        sys.exit(130)
    except BaseException:  # noqa: BLE001  (recorded in the state file and the log by execute_run)
        sys.exit(1)


def _ray_task(payload: dict[str, Any]) -> dict[str, Any]:
    """Body of a Ray task: `execute_run`; a failure is re-raised as one line (the traceback is in the log)."""
    try:
        return execute_run(payload)
    except Exception as err:  # noqa: BLE001
        raise RuntimeError(f"{type(err).__name__}: {err}") from None


# ----------------------------------------------------------------------------------------------
# Backends
# ----------------------------------------------------------------------------------------------


@dataclass
class Outcome:
    """How a run of this sweep ended: complete, skipped (complete before), failed, interrupted or conflict."""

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
    value = _metric_value(st.get("final"), run.metric)
    name = "success" if run.metric == "success" else "return"
    parts = [f"steps={st.get('steps')}"]
    if value is not None:
        parts.append(f"{name}={value:.3f}")
    if st.get("wall_s") is not None:
        parts.append(f"worker {_fmt_wall(st['wall_s'])}")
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


def run_local(runs: Sequence[PlannedRun], store: StateStore, *, workers: int, cpus_per_run: int = 1, retries: int = 0,
              progress: Callable[[PlannedRun, str, str], None] | None = None,
              target: Callable[[dict[str, Any]], None] | None = None) -> dict[str, Outcome]:
    """Run ``runs`` in at most ``workers`` fresh spawned processes at a time, each pinned to its cores.

    A worker that dies without recording a result (killed, out of memory) fails its run; a failed run is
    queued again up to ``retries`` times. Ctrl-C ends the workers and marks their runs interrupted.
    """
    import multiprocessing
    from multiprocessing.connection import wait

    progress = progress or Progress(len(runs))
    target = target or _local_child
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
                store.update(run.id, state="queued", host=_this_host(), driver_pid=os.getpid(), pid=None,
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
                error = st.get("error") if st.get("state") == "failed" else _exit_text(proc.exitcode)
                store.update(run.id, state="failed", error=error, ended=time.time())
                if attempt <= retries:
                    queue.append((run, attempt + 1))
                    progress(run, "retry", f"attempt {attempt}/{retries + 1} failed: {error}")
                else:
                    outcomes[run.id] = Outcome("failed", attempt, error)
                    progress(run, "failed", f"{error} (log {store.log_path(run.id)})")
    except KeyboardInterrupt:
        for proc, _run, _attempt in active.values():
            proc.terminate()
        for proc, run, attempt in active.values():
            proc.join(10)
            if proc.is_alive():
                proc.kill()
                proc.join()
            store.update(run.id, state="interrupted", ended=time.time())
            outcomes[run.id] = Outcome("interrupted", attempt)
            progress(run, "interrupted", "rerun the sweep to resume it from its last checkpoint")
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
    root = str(Path(__file__).resolve().parent.parent)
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
    remote = ray.remote(max_calls=1, max_retries=0)(_ray_task)
    options = {"num_cpus": cpus_per_run, "num_gpus": gpus_per_run,
               "runtime_env": {"env_vars": ray_env(cpus_per_run, gpus_per_run)}}
    pending: dict[Any, tuple[PlannedRun, int]] = {}
    seen_running: set[tuple[str, int]] = set()
    outcomes: dict[str, Outcome] = {}

    def submit(run: PlannedRun, attempt: int) -> None:
        store.update(run.id, state="queued", host=_this_host(), driver_pid=os.getpid(), pid=None, attempt=attempt,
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
            store.update(run.id, state="interrupted", ended=time.time())
            outcomes[run.id] = Outcome("interrupted", attempt)
            progress(run, "interrupted", "rerun the sweep to resume it from its last checkpoint")
        raise
    finally:
        if owns:
            ray.shutdown()
    return outcomes


# ----------------------------------------------------------------------------------------------
# Tables and the command
# ----------------------------------------------------------------------------------------------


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
    rows = [(r.id, r.cfg.suite, r.cfg.task, r.cfg.method, r.cfg.variant or "-", r.cfg.agent.name, r.cfg.seed,
             r.cfg.steps, observe(r, store).state) for r in runs]
    return _table(("id", "suite", "task", "method", "variant", "agent", "seed", "steps", "state"), rows, (6, 7))


def _fmt_wall(seconds: Any) -> str:
    if seconds is None:
        return ""
    s = float(seconds)
    return f"{s:.0f}s" if s < 120 else f"{s / 60:.1f}m" if s < 7200 else f"{s / 3600:.1f}h"


def status_table(runs: Sequence[PlannedRun], store: StateStore) -> tuple[str, dict[str, int]]:
    """Summary table (id, run, state, steps, final metric, wall time) and the count of runs per state."""
    rows, counts = [], {}
    for r in runs:
        s = observe(r, store)
        counts[s.state] = counts.get(s.state, 0) + 1
        steps = f"{s.steps or 0}/{s.total}" if s.total else (s.steps or "")
        metric = "" if s.final is None else f"{'success' if r.metric == 'success' else 'return'} {s.final:.3f}"
        rows.append((r.id, r.name, s.state, steps, metric, _fmt_wall(s.wall_s)))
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
        metric = "success" if cfg.suite == "cw10" else "return"
        with contextlib.suppress(Exception):
            import tasks as task_registry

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
    every = SweepSpec(blocks=tuple(b for g in GRIDS.values() for b in g.blocks), names=tuple(GRIDS))
    rows.append((PAPER_GRID, len(expand(every, check_methods=False)), "all of the above", "union; shared runs once"))
    return _table(("grid", "runs", "paper", "what"), rows, (1,))


def _has_grid_options(args: argparse.Namespace) -> bool:
    return any(getattr(args, k, None) is not None for k in ("grid", "spec", "suites", "tasks", "methods", "variants",
                                                            "backbones", "agents", "seeds")) or bool(args.sets)


def add_sweep_arguments(p: argparse.ArgumentParser) -> None:
    """The options of ``harness sweep`` (kept here so cli.py only registers the command)."""
    g = p.add_argument_group("grid (axis flags take comma lists; with --grid/--spec they filter it, --seeds replaces)")
    g.add_argument("--grid", default=None, help=f"named grid(s), comma-separated: {', '.join(GRIDS)}, or "
                   f"{PAPER_GRID} (all); --list-grids shows their run counts")
    g.add_argument("--spec", default=None, help="TOML or JSON grid file (see harness/sweep.py load_spec)")
    g.add_argument("--suites", default=None, help="suites (default: those of --tasks, else cw10)")
    g.add_argument("--tasks", default=None, help="task names or suite/task (default: every task of the suites)")
    g.add_argument("--methods", default=None, help="reward methods (default task-only)")
    g.add_argument("--variants", default=None, help="variants; 'default' is the method itself (default: default)")
    g.add_argument("--backbones", default=None, help="VLM backbones (vlm.backbone; several: an axis of VLM methods)")
    g.add_argument("--agents", default=None, help="agents, e.g. tqc,sac (agent.name; several: an axis)")
    g.add_argument("--seeds", default=None, help="seeds, e.g. 0-4 or 0,2,5 (default 0)")
    g.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=V[,V2...]",
                   help="one value: an override of every run (or a filter of a grid's axis); several (comma, or | "
                   "for tuple and text keys): a grid axis whose values label the variant (repeatable)")
    g.add_argument("--config", default=None, help="TOML or JSON RunConfig override file for every run")
    g.add_argument("--budget", choices=("paper", "smoke", "custom"), default=None, help="budget of every run")
    g.add_argument("--steps", type=int, default=None, help="environment steps of every run")
    g.add_argument("--out", default=None, help="root of the run directories (default runs)")
    b = p.add_argument_group("execution")
    b.add_argument("--backend", choices=BACKENDS, default="local", help="local worker processes (default) or ray")
    b.add_argument("--workers", type=int, default=None,
                   help="local: runs at a time (default: usable cores // --cpus-per-run); ray local: cluster size")
    b.add_argument("--address", default="auto", help="ray: auto, host:port, ray://host:port or local")
    b.add_argument("--cpus-per-run", type=int, default=1, help="cores (and threads) per run (default 1)")
    b.add_argument("--gpus-per-run", type=float, default=0.0, help="ray: GPUs per run, fractions share a GPU")
    b.add_argument("--retries", type=int, default=0, help="retries of a failed run (default 0)")
    v = p.add_argument_group("inspection")
    v.add_argument("--dry-run", action="store_true", help="print the run list (id, task, method, variant, seed...)")
    v.add_argument("--status", action="store_true", help="print the summary table of the sweep's runs and exit")
    v.add_argument("--list-grids", action="store_true", help="list the named grids with their run counts")


SWEEP_EPILOG = """examples:
  harness sweep --grid main --dry-run                              # the paper's Tables 1-2, 308 runs
  harness sweep --grid main --methods task-only,mvr --seeds 0-1 --budget smoke
  harness sweep --tasks window-close,faucet-close --methods task-only,mvr --backbones synthetic \\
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
    if args.gpus_per_run < 0:
        raise SweepError(f"--gpus-per-run must be >= 0, got {args.gpus_per_run}")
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
    for r in runs:
        s = observe(r, store)
        if s.state == "complete":
            skipped += 1
            progress.finished += 1
        elif s.state == "conflict":
            conflicts.append((r, s.error or ""))
            progress(r, "conflict", s.error or "")
        else:
            todo.append(r)
    workers = args.workers or max(1, len(os.sched_getaffinity(0)) // args.cpus_per_run)
    n_local = max(1, min(workers, len(todo)))
    where = (f"local, {n_local} worker(s) x {args.cpus_per_run} core(s)" if args.backend == "local"
             else f"ray at {args.address}, {args.cpus_per_run} CPU + {args.gpus_per_run:g} GPU per run")
    print(f"sweep: {len(runs)} runs in {spec.out}: {skipped} complete (skipped), {len(conflicts)} conflicting, "
          f"{len(todo)} to run ({where})", flush=True)
    t0 = time.time()
    outcomes: dict[str, Outcome] = {}
    interrupted = False
    try:
        if todo and args.backend == "local":
            outcomes = run_local(todo, store, workers=min(workers, len(todo)), cpus_per_run=args.cpus_per_run,
                                 retries=args.retries, progress=progress)
        elif todo:
            outcomes = run_ray(todo, store, address=args.address, cpus_per_run=args.cpus_per_run,
                               gpus_per_run=args.gpus_per_run, retries=args.retries, workers=args.workers,
                               progress=progress)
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
    if interrupted:
        print("\ninterrupted: rerun the same command to resume (complete runs are skipped)", file=sys.stderr)
        return 130
    print(f"\nreport: harness report {spec.out}")
    return 1 if failed else 0


__all__ = [
    "BACKENDS", "GRIDS", "LABEL_ALIASES", "Block", "Filters", "Grid", "Outcome", "PlannedRun", "Progress", "RunStatus",
    "StateStore", "SweepError", "SweepSpec", "add_sweep_arguments", "cmd_sweep", "core_shares", "count_grid",
    "execute_run", "expand", "grid_names", "load_spec", "observe", "parse_seeds", "run_id", "run_local", "run_ray",
    "spec_from_args", "split_values", "status_table", "worker_env",
]
