"""A sweep's grid file (TOML or JSON): `load_spec` reads it into named grids, blocks, per-block and shared
overrides and a RunConfig file, checking each key and value as it reads it.

A bad value is a one-line `SweepError` naming the file (and the ``[[block]]``), the key and the value as the file
wrote it; an unknown key, method, variant, task, suite, agent or grid offers the nearest valid name
(`core.registry.near_name`). The README's "Sweeps" section documents every key (`SPEC_KEYS`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace
from functools import partial
from pathlib import Path
from typing import Any, TypeVar

from core.config import ConfigError, flatten, read_config_file
from core.registry import UnknownNameError, near_name
from experiments import Block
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

SPEC_BLOCK_KEYS = ("suites", "tasks", "methods", "variants", "agents", "backbones", "seeds", "set", "values")
SPEC_KEYS = ("grid", "block", "budget", "steps", "out", "config", *SPEC_BLOCK_KEYS)
SPEC_NAME_KEYS = ("grid", "suites", "tasks", "methods", "variants", "agents", "backbones")
"""Spec keys that hold names: a comma-separated string or a list of strings."""

T = TypeVar("T")


def _stated(where: str, key: str, value: Any, check: Callable[[], T]) -> T:
    """``check()``; its error reworded to name where the value was written: ``grid spec F: key = value: why``."""
    try:
        return check()
    except (SweepError, ConfigError, UnknownNameError) as err:
        raise SweepError(f"{where}: {key} = {value!r}: {err}") from None


def _unknown_keys(data: dict[str, Any], valid: Sequence[str], where: str) -> None:
    """Fail naming each key of ``data`` that is not in ``valid``, with the nearest valid one."""
    unknown = sorted(set(data) - set(valid))
    if unknown:
        named = [f"{k} (did you mean {near}?)" if (near := near_name(k, valid)) else k for k in unknown]
        raise SweepError(f"{where}: unknown key(s) {', '.join(named)}; valid: {', '.join(valid)}")


def _known(where: str, key: str, value: Any, names: Sequence[str | None], kind: str, valid: Sequence[str],
           plural: str | None = None) -> None:
    """Each name is one of ``valid`` (None, a 'default' spelling, passes); else fail with the nearest."""
    for name in names:
        if name is not None and name not in valid:
            raise SweepError(f"{where}: {key} = {value!r}: {UnknownNameError(kind, name, list(valid), plural)}")


def _check_tasks(where: str, data: dict[str, Any], tasks: tuple[str, ...], suites: tuple[str, ...]) -> None:
    """The block's suites are registered and each of its tasks belongs to one of them (``task`` or ``suite/task``)."""
    import tasks as task_registry

    _known(where, "suites", data.get("suites"), suites, "suite", task_registry.SUITES.names())
    valid = [t.key for s in suites for t in task_registry.suite_tasks(s)]
    for name in tasks:
        if name not in valid and not any(k.split("/", 1)[1] == name for k in valid):
            bare = [k.split("/", 1)[1] for k in valid]
            near = near_name(name, valid if "/" in name else bare)
            hint = f" Did you mean {near!r}?" if near else ""
            raise SweepError(f"{where}: tasks = {data.get('tasks')!r}: unknown task {name!r} of suite(s) "
                             f"{', '.join(suites)}; valid tasks: {', '.join(valid)}.{hint}")


def _axis_values(where: str, key: str, values: Any) -> tuple[Any, ...]:
    """The values of a ``values`` entry (a list, or a string split like ``--set``), each checked for its key."""
    shown = f"values.{key}"
    items = tuple(values) if isinstance(values, list) else tuple(_stated(where, shown, values,
                                                                         lambda: split_values(key, str(values))))
    for v in items:
        _stated(where, shown, values, partial(canonical, key, v))
    return items


def _check_set(where: str, table: dict[str, Any]) -> dict[str, Any]:
    """A ``set`` table's dotted overrides, each key known and each value of its key's type (a moved field's old key
    read as its key today)."""
    flat = flatten(table)
    for key, value in flat.items():
        _stated(where, f"set.{key}", value, partial(canonical, key, value))
    return current_keys(flat)


def _block_from_mapping(data: dict[str, Any], where: str) -> tuple[Block, dict[str, Any]]:
    from methods import METHODS
    from runtime.agent_kinds import agent_names

    _unknown_keys(data, SPEC_BLOCK_KEYS, where)
    seeds = data.get("seeds", (0,))
    text = str(seeds) if isinstance(seeds, str | int) else ",".join(map(str, seeds))
    seeds = parse_seeds(text, where=f"{where}: seeds = {data.get('seeds')!r}")
    axes: dict[str, tuple[Any, ...]] = {}
    if "agents" in data:
        axes["agent.name"] = tuple(split_names(data["agents"]) or ())
        _known(where, "agents", data["agents"], axes["agent.name"], "agent", agent_names())
    if "backbones" in data:
        axes["vlm.backbone"] = tuple(none_token(b) for b in (split_names(data["backbones"]) or ()))
        check_backbones(axes["vlm.backbone"], f"{where}: backbones = {data['backbones']!r}")
    for key, values in flatten(data.get("values", {})).items():
        axes[current_key(key)] = _axis_values(where, key, values)
    tasks = tuple(split_names(data.get("tasks")) or ())
    suites = tuple(split_names(data.get("suites")) or ()) or _stated(where, "tasks", data.get("tasks"),
                                                                     lambda: suites_of(tasks))
    _check_tasks(where, data, tasks, suites)
    methods = tuple(split_names(data.get("methods")) or (DEFAULT_METHOD,))
    _known(where, "methods", data.get("methods"), methods, "method", METHODS.names())
    variants = variant_tokens(split_names(data.get("variants")) or (None,))
    owned = sorted({v for m in methods for v in METHODS.info(m).variants})
    _known(where, "variants", data.get("variants"), variants, "variant", owned,
           plural=f"variants of {', '.join(methods)}")
    block = Block(suites=suites, tasks=tasks, methods=methods, variants=variants,
                  axes=tuple((k, v) for k, v in axes.items() if len(v) > 1), seeds=seeds)
    fixed = _check_set(where, data.get("set", {}))
    return block, {**fixed, **{k: v[0] for k, v in axes.items() if len(v) == 1}}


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
    where = f"grid spec {p}"
    _unknown_keys(data, SPEC_KEYS, where)
    _check_spec_types(data, where)
    if "block" in data:
        if not isinstance(data["block"], list) or not all(isinstance(b, dict) for b in data["block"]):
            raise SweepError(f"{where}: block must be a list of tables ([[block]] in TOML), got {data['block']!r}")
        for i, b in enumerate(data["block"]):
            _check_spec_types(b, f"{where}, block {i + 1}")
    names = _stated(where, "grid", data.get("grid"), lambda: grid_names(data.get("grid")))
    for key in ("budget", "steps"):
        if key in data:
            _stated(where, key, data[key], partial(canonical, key, data[key]))
    shared: dict[str, Any] = {k: data[k] for k in ("budget", "steps", "out") if k in data}
    shared.update(_check_set(where, data.get("set", {})))
    config_file = str(p.parent / data["config"]) if data.get("config") else None
    if config_file is not None and not Path(config_file).is_file():
        raise SweepError(f"{where}: config = {data['config']!r}: {config_file} is not a file (a RunConfig file, "
                         "relative to the spec's folder)")
    axis_keys = [k for k in SPEC_BLOCK_KEYS if k in data and k not in ("set", "values")]
    blocks: list[Block] = []
    sets: list[dict[str, Any]] = []
    if "block" in data:
        if axis_keys:
            raise SweepError(f"{where}: put {', '.join(axis_keys)} inside the [[block]] tables or at the top "
                             "level, not both")
        for i, b in enumerate(data["block"]):
            block, bset = _block_from_mapping(b, f"{where}, block {i + 1}")
            blocks.append(block)
            sets.append(bset)
    elif axis_keys:
        block, _ = _block_from_mapping({k: data[k] for k in axis_keys}, where)
        blocks.append(block)
        sets.append({})
    if not blocks and not names:
        raise SweepError(f"{where} defines no runs: give `grid = [...]`, block keys or [[block]] tables")
    global_axes = {current_key(k): _axis_values(where, k, v) for k, v in flatten(data.get("values", {})).items()}
    shared.update({k: v[0] for k, v in global_axes.items() if len(v) == 1})
    global_axes = {k: v for k, v in global_axes.items() if len(v) > 1}
    if global_axes:
        blocks = [replace(b, axes=tuple({**dict(b.axes), **global_axes}.items())) for b in blocks]
    return names, blocks, sets, shared, config_file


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
