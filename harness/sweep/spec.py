"""Sweep specifications: the grid of a sweep (`SweepSpec`) from named grids, a TOML/JSON file or CLI flags.

A grid is a union of *blocks* (`experiments.Block`); a block is a cartesian product of suites/tasks x
methods x variants x value axes x seeds. Value axes are config keys with several values: ``--agents``
(``agent.name``), ``--backbones`` (``vlm.backbone``) and ``--set key=v1,v2`` (any key). Named grids
(``--grid main``, `experiments.GRIDS`) encode the paper's studies; ``--spec FILE`` reads a TOML/JSON grid
(`load_spec`). CLI flags applied to a named or file grid narrow it (`Filters`, `restrict`).

Overrides of one method's own section (`runtime.config.section_owner`, from the method registry) are
applied only to that method's runs.

A ``--set`` of a key that has a flag of its own (`DEDICATED_FLAGS`: budget, steps, agent.name, vlm.backbone)
that contradicts the flag fails naming both; ``out``, ``seed`` and the other identity keys are never ``--set``
(`IDENTITY_FLAGS`). Backbone names are checked against the registry (`check_backbones`) whether or not a
method of the sweep uses a backbone.
"""

from __future__ import annotations

import argparse
import functools
import types
import typing
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, get_args, get_origin

from core.config import ConfigError, flatten, load_config_file, parse_set_args, parse_value, read_table
from experiments import GRIDS, PAPER_GRID, Block
from runtime.config import RunConfig, all_keys, resolve_config, section_owner

DEFAULT_TOKENS = ("default", "none", "null", "")
"""Spellings of 'no variant' / 'the method's default backbone' in ``--variants`` and ``--backbones``."""
IDENTITY_FLAGS = {"suite": "--suites", "task": "--tasks", "method": "--methods", "variant": "--variants",
                  "label": "a value axis (--set KEY=V1,V2)", "seed": "--seeds", "out": "--out"}
"""Keys that place a run (its directory); they have their own flags (the label: the axes), never ``--set``."""
DEFAULT_METHOD = RunConfig.method
"""The method of a block that names none (the config's default method, the task-reward baseline)."""


class SweepError(ValueError):
    """A bad grid or sweep option; the message names the bad value and the valid choices."""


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
def _key_types(registered: tuple[str, ...]) -> dict[str, Any]:
    """Every dotted key with its type: the run's sections and each method's section (cached per registry state)."""
    return {k: t for k, t, _, _ in all_keys()}


def _key_type(key: str) -> Any:
    from methods import METHODS

    types_ = _key_types(tuple(METHODS.names()))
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

    ``agent.gamma=0.9,0.95,0.99`` is three values; ``agent.net_arch=32,32`` is one (a tuple), and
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


def for_method(overrides: dict[str, Any], method: str) -> dict[str, Any]:
    """``overrides`` without the keys of other methods' sections (they do not apply to ``method``'s runs)."""
    return {k: v for k, v in overrides.items() if section_owner(k) in (None, method)}


def merged_overrides(overrides: dict[str, Any], config_file: str | Path | None) -> dict[str, Any]:
    """The RunConfig file's dotted values, then ``overrides`` (the precedence `resolve_config` gives them)."""
    try:
        merged = dict(load_config_file(config_file)) if config_file is not None else {}
    except ConfigError as err:
        raise SweepError(str(err)) from None
    merged.update(overrides)
    return merged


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
        merged = merged_overrides(self.overrides, self.config_file)
        try:
            return Path(resolve_config(for_method(merged, str(merged.get("method", DEFAULT_METHOD)))).out)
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
            out.extend(g for g in GRIDS if GRIDS[g].in_paper)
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


def canonical_block(block: Block) -> Block:
    """``block`` with its variants' 'default' spellings as None and its axis values parsed to their key's type."""
    return replace(block, variants=_variant_tokens(block.variants),
                   axes=tuple((k, tuple(dict.fromkeys(canonical(k, v) for v in vals))) for k, vals in block.axes))


SPEC_BLOCK_KEYS = ("suites", "tasks", "methods", "variants", "agents", "backbones", "seeds", "set", "values")
SPEC_KEYS = ("grid", "block", "budget", "steps", "out", "config", *SPEC_BLOCK_KEYS)


def _block_from_mapping(data: dict[str, Any], where: str) -> tuple[Block, dict[str, Any]]:
    unknown = sorted(set(data) - set(SPEC_BLOCK_KEYS))
    if unknown:
        raise SweepError(f"{where}: unknown key(s) {', '.join(unknown)}; valid: {', '.join(SPEC_BLOCK_KEYS)}")
    seeds = data.get("seeds", (0,))
    seeds = parse_seeds(seeds) if isinstance(seeds, str | int) else parse_seeds(",".join(map(str, seeds)))
    axes: dict[str, tuple[Any, ...]] = {}
    if "agents" in data:
        axes["agent.name"] = tuple(_names(data["agents"]) or ())
    if "backbones" in data:
        axes["vlm.backbone"] = tuple(_none_token(b) for b in (_names(data["backbones"]) or ()))
    for key, values in flatten(data.get("values", {})).items():
        axes[key] = tuple(values) if isinstance(values, list) else tuple(split_values(key, str(values)))
    tasks = tuple(_names(data.get("tasks")) or ())
    suites = tuple(_names(data.get("suites")) or ()) or _suites_of(tasks)
    block = Block(suites=suites, tasks=tasks, methods=tuple(_names(data.get("methods")) or (DEFAULT_METHOD,)),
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
    try:
        data = read_table(p, "grid spec")
    except ConfigError as err:
        raise SweepError(str(err)) from None
    unknown = sorted(set(data) - set(SPEC_KEYS))
    if unknown:
        raise SweepError(f"grid spec {p}: unknown key(s) {', '.join(unknown)}; valid: {', '.join(SPEC_KEYS)}")
    _check_spec_types(data, f"grid spec {p}")
    if "block" in data:
        if not isinstance(data["block"], list) or not all(isinstance(b, dict) for b in data["block"]):
            raise SweepError(f"grid spec {p}: block must be a list of tables ([[block]] in TOML), "
                             f"got {data['block']!r}")
        for i, b in enumerate(data["block"]):
            _check_spec_types(b, f"grid spec {p}, block {i + 1}")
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


SPEC_NAME_KEYS = ("grid", "suites", "tasks", "methods", "variants", "agents", "backbones")
"""Spec keys that hold names: a comma-separated string or a list of strings."""


def _check_spec_types(data: dict[str, Any], where: str) -> None:
    """Each key of a spec table holds the kind of value it takes (names, seeds, tables of keys, paths)."""

    def fail(key: str, expected: str) -> None:
        raise SweepError(f"{where}: {key} must be {expected}, got {data[key]!r}")

    for key in SPEC_NAME_KEYS:
        v = data.get(key)
        if key in data and not (isinstance(v, str) or (isinstance(v, list) and all(isinstance(x, str) for x in v))):
            fail(key, "a name or a list of names")
    v = data.get("seeds")
    if "seeds" in data and not (isinstance(v, str) or (isinstance(v, int) and not isinstance(v, bool)) or (
            isinstance(v, list) and all(isinstance(x, int) and not isinstance(x, bool) for x in v))):
        fail("seeds", 'seeds like "0-4" or a list of integers')
    for key in ("set", "values"):
        if key in data and not isinstance(data[key], dict):
            fail(key, "a table of config keys")
    for key in ("out", "config"):
        if key in data and not isinstance(data[key], str):
            fail(key, "a path")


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


DEDICATED_FLAGS = {"budget": "--budget", "steps": "--steps", "agent.name": "--agents", "vlm.backbone": "--backbones"}
"""Config keys with a sweep flag of their own: a ``--set`` of one that contradicts its flag fails naming both."""


def _check_not_contradicting(args: argparse.Namespace, key: str, raw: str, values: tuple[Any, ...]) -> None:
    """``--set key=raw`` with the key's own flag given too: the same value(s) pass, different ones fail."""
    flag = DEDICATED_FLAGS.get(key)
    given = getattr(args, flag.removeprefix("--"), None) if flag else None
    if flag is None or given is None:
        return
    flag_values = _names(given) if isinstance(given, str) and key in ("agent.name", "vlm.backbone") else (given,)
    if {canonical(key, v) for v in values} != {canonical(key, v) for v in flag_values or ()}:
        raise SweepError(f"--set {key}={raw} contradicts {flag} {given}; give {key} once (the flag or the --set)")


def check_backbones(names: Iterable[Any], where: str = "vlm.backbone") -> None:
    """Each backbone name is registered (or a ``clip:<model>/<tag>``), whether or not a method of the sweep uses
    one; None (the method's default) passes. An unknown name fails listing the valid ones."""
    from core.registry import UnknownNameError
    from vlm.backbones import backbone_factory

    for name in names:
        if _none_token(name) is None:
            continue
        try:
            backbone_factory(str(name))
        except (UnknownNameError, ValueError) as err:
            raise SweepError(f"{where}: {err}") from None


def _sweep_backbones(blocks: Sequence[Block], block_sets: Sequence[dict[str, Any]],
                     shared: dict[str, Any]) -> list[Any]:
    """Every backbone a sweep names: in its blocks' axes, the blocks' fixed overrides and the shared ones."""
    found = [v for b in blocks for k, vals in b.axes if k == "vlm.backbone" for v in vals]
    found += [d["vlm.backbone"] for d in (*block_sets, shared) if "vlm.backbone" in d]
    return found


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
        block_sets += [dict(b.sets) for b in GRIDS[n].blocks]
    axes: dict[str, tuple[Any, ...]] = {}  # axis flags: several values sweep, one value overrides (or filters)
    if args.agents is not None:
        axes["agent.name"] = _names(args.agents) or ()
    if args.backbones is not None:
        axes["vlm.backbone"] = tuple(_none_token(b) for b in (_names(args.backbones) or ()))
        check_backbones(axes["vlm.backbone"], "--backbones")
    for key, raw in parse_set_args(args.sets).items():
        if key in IDENTITY_FLAGS:
            raise SweepError(f"--set {key}=...: {key} is part of a run's identity; use {IDENTITY_FLAGS[key]} instead")
        values = tuple(split_values(key, raw))
        _check_not_contradicting(args, key, raw, values)
        if key == "vlm.backbone":
            check_backbones(values, f"--set {key}")
        axes[key] = values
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
                if (r := restrict(canonical_block(b), f)) is not None]
        if not kept:
            what = ", ".join(names) or str(args.spec)
            raise SweepError(f"the filters (--suites/--tasks/--methods/--variants/--agents/--backbones/--set) leave no "
                             f"runs in {what}")
        blocks, block_sets = [b for b, _ in kept], [s for _, s in kept]
    else:
        tasks_ = _names(args.tasks) or ()
        suites = _names(args.suites) or _suites_of(tasks_)
        blocks = [Block(suites=suites, tasks=tasks_, methods=_names(args.methods) or (DEFAULT_METHOD,),
                        variants=variants or (None,), axes=tuple((k, v) for k, v in axes.items() if len(v) > 1),
                        seeds=seeds or (0,))]
        block_sets = [{k: v[0] for k, v in axes.items() if len(v) == 1}]
    for name, key in (("budget", "budget"), ("steps", "steps"), ("out", "out")):
        if getattr(args, name, None) is not None:
            shared[key] = getattr(args, name)
    check_backbones(_sweep_backbones(blocks, block_sets, shared))
    return SweepSpec(blocks=tuple(blocks), overrides=shared, config_file=config_file, names=names,
                     block_sets=tuple(block_sets))


