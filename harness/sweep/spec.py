"""Sweep specifications: the grid of a sweep (`SweepSpec`) from named grids, a TOML/JSON file or CLI flags
(`spec_from_args`), and the CLI filters that narrow a grid (`Filters`, `restrict`).

A grid is a union of *blocks* (`experiments.Block`); a block is a cartesian product of suites/tasks x
methods x variants x value axes x seeds. Value axes are config keys with several values: ``--agents``
(``agent.name``), ``--backbones`` (``vlm.backbone``) and ``--set key=v1,v2`` (any key). Named grids
(``--grid main``, `experiments.GRIDS`) encode the paper's studies; ``--spec FILE`` reads a TOML/JSON grid
(`harness.sweep.specfile.load_spec`). CLI flags applied to a named or file grid narrow it (`Filters`, `restrict`).

Overrides of one method's own section (`runtime.config.section_owner`, from the method registry) are
applied only to that method's runs.

A ``--set`` of a key that has a flag of its own (`DEDICATED_FLAGS`: budget, steps, agent.name, vlm.backbone)
that contradicts the flag fails naming both; ``out``, ``seed`` and the other identity keys are never ``--set``
(`IDENTITY_FLAGS`). Backbone names are checked against the registry (`values.check_backbones`) whether or not a
method of the sweep uses a backbone.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from core.config import ConfigError, load_config_file, parse_set_args
from experiments import GRIDS, Block
from harness.sweep.specfile import load_spec
from harness.sweep.values import (
    DEFAULT_METHOD,
    SweepError,
    canonical,
    check_backbones,
    current_key,
    current_keys,
    grid_names,
    none_token,
    parse_seeds,
    split_names,
    split_values,
    suites_of,
    variant_tokens,
)
from runtime.config import resolve_config, section_owner

IDENTITY_FLAGS = {"suite": "--suites", "task": "--tasks", "method": "--methods", "variant": "--variants",
                  "label": "a value axis (--set KEY=V1,V2)", "seed": "--seeds", "out": "--out"}
"""Keys that place a run (its directory); they have their own flags (the label: the axes), never ``--set``."""


def for_method(overrides: dict[str, Any], method: str) -> dict[str, Any]:
    """``overrides`` without the keys of other methods' sections (they do not apply to ``method``'s runs)."""
    return {k: v for k, v in overrides.items() if section_owner(k) in (None, method)}


def merged_overrides(overrides: dict[str, Any], config_file: str | Path | None) -> dict[str, Any]:
    """The RunConfig file's dotted values, then ``overrides`` (the precedence `resolve_config` gives them), a moved
    field's old key read as its key today."""
    try:
        merged = current_keys(load_config_file(config_file)) if config_file is not None else {}
    except ConfigError as err:
        raise SweepError(str(err)) from None
    merged.update(current_keys(overrides))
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
    """``block`` with its variants' 'default' spellings as None, its axis keys as today's config names them (a moved
    field's old key read as its key) and its axis values parsed to their key's type."""
    return replace(block, variants=variant_tokens(block.variants),
                   axes=tuple((current_key(k), tuple(dict.fromkeys(canonical(k, v) for v in vals)))
                              for k, vals in block.axes))


DEDICATED_FLAGS = {"budget": "--budget", "steps": "--steps", "agent.name": "--agents", "vlm.backbone": "--backbones"}
"""Config keys with a sweep flag of their own: a ``--set`` of one that contradicts its flag fails naming both."""


def _check_not_contradicting(args: argparse.Namespace, key: str, raw: str, values: tuple[Any, ...]) -> None:
    """``--set key=raw`` with the key's own flag given too: the same value(s) pass, different ones fail."""
    flag = DEDICATED_FLAGS.get(key)
    given = getattr(args, flag.removeprefix("--"), None) if flag else None
    if flag is None or given is None:
        return
    flag_values = split_names(given) if isinstance(given, str) and key in ("agent.name", "vlm.backbone") else (given,)
    if {canonical(key, v) for v in values} != {canonical(key, v) for v in flag_values or ()}:
        raise SweepError(f"--set {key}={raw} contradicts {flag} {given}; give {key} once (the flag or the --set)")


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
        axes["agent.name"] = split_names(args.agents) or ()
    if args.backbones is not None:
        axes["vlm.backbone"] = tuple(none_token(b) for b in (split_names(args.backbones) or ()))
        check_backbones(axes["vlm.backbone"], "--backbones")
    for typed, raw in parse_set_args(args.sets).items():
        key = current_key(typed)  # a moved field's old key (vlm.synthetic_noise) is its key (synthetic.noise)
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
    variants = variant_tokens(split_names(args.variants) or ()) if args.variants is not None else None
    if blocks:
        f = Filters(suites=split_names(args.suites), tasks=split_names(args.tasks), methods=split_names(args.methods),
                    variants=variants, seeds=seeds,
                    axes={k: tuple(dict.fromkeys(canonical(k, v) for v in vals)) for k, vals in axes.items()})
        kept = [(r[0], {**current_keys(s), **r[1]}) for b, s in zip(blocks, block_sets, strict=True)
                if (r := restrict(canonical_block(b), f)) is not None]
        if not kept:
            what = ", ".join(names) or str(args.spec)
            raise SweepError(f"the filters (--suites/--tasks/--methods/--variants/--agents/--backbones/--set) leave no "
                             f"runs in {what}")
        blocks, block_sets = [b for b, _ in kept], [s for _, s in kept]
    else:
        tasks_ = split_names(args.tasks) or ()
        suites = split_names(args.suites) or suites_of(tasks_)
        blocks = [Block(suites=suites, tasks=tasks_, methods=split_names(args.methods) or (DEFAULT_METHOD,),
                        variants=variants or (None,), axes=tuple((k, v) for k, v in axes.items() if len(v) > 1),
                        seeds=seeds or (0,))]
        block_sets = [{k: v[0] for k, v in axes.items() if len(v) == 1}]
    for name, key in (("budget", "budget"), ("steps", "steps"), ("out", "out")):
        if getattr(args, name, None) is not None:
            shared[key] = getattr(args, name)
    check_backbones(_sweep_backbones(blocks, block_sets, shared))
    return SweepSpec(blocks=tuple(blocks), overrides=shared, config_file=config_file, names=names,
                     block_sets=tuple(block_sets))
