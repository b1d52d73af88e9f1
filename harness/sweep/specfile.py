"""A sweep's grid file (TOML or JSON): `load_spec` reads it into named grids, blocks, per-block and shared
overrides and a RunConfig file, checking that each key holds the kind of value it takes."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

from core.config import ConfigError, flatten, read_config_file
from experiments import Block
from harness.sweep.values import (
    DEFAULT_METHOD,
    SweepError,
    grid_names,
    none_token,
    parse_seeds,
    split_names,
    split_values,
    suites_of,
    variant_tokens,
)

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
        axes["agent.name"] = tuple(split_names(data["agents"]) or ())
    if "backbones" in data:
        axes["vlm.backbone"] = tuple(none_token(b) for b in (split_names(data["backbones"]) or ()))
    for key, values in flatten(data.get("values", {})).items():
        axes[key] = tuple(values) if isinstance(values, list) else tuple(split_values(key, str(values)))
    tasks = tuple(split_names(data.get("tasks")) or ())
    suites = tuple(split_names(data.get("suites")) or ()) or suites_of(tasks)
    block = Block(suites=suites, tasks=tasks, methods=tuple(split_names(data.get("methods")) or (DEFAULT_METHOD,)),
                  variants=variant_tokens(split_names(data.get("variants")) or (None,)),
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
        data = read_config_file(p, "grid spec")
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
