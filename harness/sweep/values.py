"""The values a sweep is stated in: names, seeds, the 'default' spellings, named grids, tasks' suites and config
values parsed to their key's type, with `SweepError` for a bad one (naming the valid choices)."""

from __future__ import annotations

import functools
import types
import typing
from collections.abc import Iterable, Sequence
from typing import Any, get_args, get_origin

from core.config import ConfigError, parse_value
from core.registry import near_name
from experiments import GRIDS, PAPER_GRID
from runtime.config import RunConfig, all_keys

DEFAULT_TOKENS = ("default", "none", "null", "")
"""Spellings of 'no variant' / 'the method's default backbone' in ``--variants`` and ``--backbones``."""
DEFAULT_METHOD = RunConfig.method
"""The method of a block that names none (the config's default method, the task-reward baseline)."""


class SweepError(ValueError):
    """A bad grid or sweep option; the message names the bad value and the valid choices."""


def parse_seeds(text: str, where: str | None = None) -> tuple[int, ...]:
    """``"0-4"`` -> (0, 1, 2, 3, 4); ``"0,2,5-6"`` -> (0, 2, 5, 6); bad text fails naming it and where it was given
    (``where``, e.g. ``grid spec F: seeds = [0, -1]``; default the flag: ``--seeds '0-x'``)."""
    where = where or f"--seeds {text!r}"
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
            raise SweepError(f"{where}: expected seeds like 0-4 or 0,2,5-6; {part!r} is not valid") from None
    if not seeds or min(seeds) < 0:
        raise SweepError(f"{where}: expected non-negative seeds like 0-4 or 0,2,5-6")
    return tuple(dict.fromkeys(seeds))


def split_names(text: str | Sequence[str] | None) -> tuple[str, ...] | None:
    """``"a, b"`` or ``["a", "b"]`` -> ("a", "b"), blanks dropped; None stays None (the option was not given)."""
    if text is None:
        return None
    items = text.split(",") if isinstance(text, str) else [str(x) for x in text]
    return tuple(s.strip() for s in items if s.strip())


def none_token(value: Any) -> Any:
    """None for a `DEFAULT_TOKENS` spelling (or None), else ``value`` unchanged."""
    return None if value is None or (isinstance(value, str) and value.strip().lower() in DEFAULT_TOKENS) else value


def variant_tokens(items: Iterable[str | None]) -> tuple[str | None, ...]:
    """Variant names with their 'default' spellings as None, each once, in order."""
    return tuple(dict.fromkeys(none_token(v) for v in items))


def _registry_state() -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The registered methods and config sections: what the keys of a run's config depend on."""
    from core.config_sections import SECTIONS
    from methods import METHODS

    return tuple(METHODS.names()), tuple(SECTIONS.names())


@functools.cache
def _key_types(registered: tuple[tuple[str, ...], tuple[str, ...]]) -> dict[str, Any]:
    """Every dotted key with its type: the run's sections, the registered suites' and backbones' sections and each
    method's section (cached per registry state)."""
    return {k: t for k, t, _, _ in all_keys()}


@functools.cache
def _moved_keys(registered: tuple[tuple[str, ...], tuple[str, ...]]) -> dict[str, str]:
    """Old key of every moved field (``vlm.synthetic_noise``) -> its key today (``synthetic.noise``), over every
    registered method's run config (cached per registry state)."""
    from runtime.runs import run_identity_rules

    out: dict[str, str] = {}
    for method in registered[0]:
        out.update(run_identity_rules(method).new_keys)
    return out


def current_key(key: str) -> str:
    """``key`` as today's config names it: a moved field's old key becomes its key, any other stays as it is."""
    return _moved_keys(_registry_state()).get(key, key)


def former_key(key: str) -> str:
    """The key a moved field had before (what run labels keep naming, so run directories hold), else ``key``."""
    key = current_key(key)
    return next((old for old, new in _moved_keys(_registry_state()).items() if new == key), key)


def current_keys(values: dict[str, Any]) -> dict[str, Any]:
    """Dotted overrides with each moved field's old key read as its key today (a later entry wins a tie)."""
    return {current_key(k): v for k, v in values.items()}


def _key_type(key: str) -> Any:
    types_ = _key_types(_registry_state())
    key = current_key(key)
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
        raw = none_token(raw)
    try:
        return parse_value(key, typ, raw)
    except ConfigError as err:
        raise SweepError(str(err)) from None


def grid_names(text: str | Sequence[str] | None) -> tuple[str, ...]:
    """Named grids from ``--grid a,b`` (``paper``: all of them); unknown names fail listing the grids."""
    names = split_names(text) or ()
    out: list[str] = []
    for n in names:
        if n == PAPER_GRID:
            out.extend(g for g in GRIDS if GRIDS[g].in_paper)
        elif n in GRIDS:
            out.append(n)
        else:
            near = near_name(n, [*GRIDS, PAPER_GRID])
            hint = f" Did you mean {near!r}?" if near else ""
            raise SweepError(f"unknown grid {n!r}; named grids: {', '.join([*GRIDS, PAPER_GRID])} "
                             f"(harness sweep --list-grids shows them with their run counts).{hint}")
    return tuple(dict.fromkeys(out))


def suites_of(task_names: Sequence[str]) -> tuple[str, ...]:
    """The suites that hold the given task names (``suite/task`` names their suite); unknown tasks fail naming the
    valid ones and the nearest."""
    import tasks as task_registry

    if not task_names:
        return ("cw10",)
    suites: list[str] = []
    for name in task_names:
        if "/" in name and name in task_registry.TASKS:
            suites.append(name.split("/", 1)[0])
            continue
        found = [s for s in task_registry.SUITES.names() if any(t.name == name for t in task_registry.suite_tasks(s))]
        if not found:
            every = task_registry.TASKS.names()
            bare = [k.split("/", 1)[1] for k in every]
            near = near_name(name, every if "/" in name else bare)
            hint = f" Did you mean {near!r}?" if near else ""
            raise SweepError(f"unknown task {name!r}; valid tasks: {', '.join(every)}.{hint}")
        suites.extend(found)
    return tuple(dict.fromkeys(suites))


def check_backbones(names: Iterable[Any], where: str = "vlm.backbone") -> None:
    """Each backbone name is registered (or a ``clip:<model>/<tag>``), whether or not a method of the sweep uses
    one; None (the method's default) passes. An unknown name fails listing the valid ones."""
    from core.registry import UnknownNameError
    from vlm.backbones import backbone_factory

    for name in names:
        if none_token(name) is None:
            continue
        try:
            backbone_factory(str(name))
        except (UnknownNameError, ValueError) as err:
            raise SweepError(f"{where}: {err}") from None
