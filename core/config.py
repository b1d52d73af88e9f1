"""The typed-config machinery: frozen dataclass sections, field docstrings, ``--set`` parsing, validation.

A config is a tree of frozen dataclasses. Each section class names its dotted prefix in ``SECTION`` (a
ClassVar, so not a field) and documents every field with the string literal after it; ``iter_keys``
turns the tree into dotted keys, ``parse_value`` converts CLI strings by the field's type, and
``check_numbers`` rejects NaN and infinities in every numeric field, in one place for every section.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import json
import math
import tomllib
import types
import typing
from dataclasses import fields, is_dataclass, replace
from difflib import get_close_matches
from functools import cache
from pathlib import Path
from typing import Any, Literal, get_args, get_origin


class ConfigError(ValueError):
    """A bad configuration key or value; the message names the key and what would be valid."""


# ----------------------------------------------------------------------------------------------
# Field documentation and keys
# ----------------------------------------------------------------------------------------------


@cache
def field_docs(cls: type) -> dict[str, str]:
    """The attribute docstrings of a dataclass (the string literal after each field), base classes included."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if klass is object or not is_dataclass(klass):
            continue
        try:
            tree = ast.parse(inspect.getsource(klass))
        except (OSError, TypeError):  # a class made at run time (`make_dataclass`) has no source
            continue
        body = tree.body[0].body  # type: ignore[attr-defined]
        for prev, node in zip(body, body[1:], strict=False):
            if (
                isinstance(prev, ast.AnnAssign)
                and isinstance(prev.target, ast.Name)
                and isinstance(node, ast.Expr)
                and isinstance(node.value, ast.Constant)
                and isinstance(node.value.value, str)
            ):
                docs[prev.target.id] = " ".join(node.value.value.split())
    return docs


@cache
def type_hints(cls: type) -> dict[str, Any]:
    """Resolved field types of a config class (cached: validation asks for them on every field check)."""
    return typing.get_type_hints(cls)


def section_doc(cls: type) -> str:
    """The first line of a section class's docstring."""
    return (inspect.getdoc(cls) or "").split("\n")[0]


def iter_keys(cls: type, prefix: str = "") -> list[tuple[str, Any, Any, str]]:
    """All dotted keys of a config class: (key, type, default, docstring)."""
    out = []
    default = cls()
    hints = type_hints(cls)
    docs = field_docs(cls)
    for f in fields(cls):
        typ = hints[f.name]
        value = getattr(default, f.name)
        if is_dataclass(typ):
            out.extend(iter_keys(typ, prefix + f.name + "."))
        else:
            out.append((prefix + f.name, typ, value, docs.get(f.name, "")))
    return out


def describe_type(typ: Any) -> str:
    """Human text for a field type, used in error messages: 'one of tqc, sac', 'integer', ..."""
    origin = get_origin(typ)
    if origin is Literal:
        return "one of " + ", ".join(str(a) for a in get_args(typ))
    if origin in (typing.Union, types.UnionType):
        inner = [describe_type(a) for a in get_args(typ) if a is not type(None)]
        return " or ".join(inner) + " or none"
    if origin is tuple:
        if get_args(typ)[0] is str:
            return "comma-separated names, e.g. az000,az180"
        return "comma-separated integers, e.g. 256,256,256"
    return {int: "an integer", float: "a number", bool: "true or false", str: "a string"}.get(typ, str(typ))


# ----------------------------------------------------------------------------------------------
# Parsing and overrides
# ----------------------------------------------------------------------------------------------


def parse_value(key: str, typ: Any, raw: Any) -> Any:
    """Convert a CLI string (or a file value) to the field's type; fail naming the key and valid values."""
    origin = get_origin(typ)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in get_args(typ) if a is not type(None)]
        if raw is None or (isinstance(raw, str) and raw.lower() in ("none", "null", "")):
            return None
        return parse_value(key, args[0], raw)
    if origin is Literal:
        choices = get_args(typ)
        if raw not in choices:
            raise ConfigError(f"{key}={raw!r} is not valid; choose one of: {', '.join(map(str, choices))}")
        return raw
    if origin is tuple:
        try:
            items = raw if isinstance(raw, list | tuple) else [s for s in str(raw).replace(" ", "").split(",") if s]
            if get_args(typ)[0] is str:
                return tuple(str(x) for x in items)
            return tuple(int(x) for x in items)
        except (TypeError, ValueError):
            raise ConfigError(f"{key}={raw!r} is not valid; expected {describe_type(typ)}") from None
    try:
        if typ is bool:
            if isinstance(raw, bool):
                return raw
            low = str(raw).lower()
            if low in ("1", "true", "yes", "on"):
                return True
            if low in ("0", "false", "no", "off"):
                return False
            raise ValueError
        if typ is int:
            if isinstance(raw, bool):
                raise ValueError
            if isinstance(raw, str):
                as_float = float(raw.replace("_", ""))
                if as_float != int(as_float):
                    raise ValueError
                return int(as_float)
            if isinstance(raw, float) and raw != int(raw):
                raise ValueError
            return int(raw)
        if typ is float:
            if isinstance(raw, bool):
                raise ValueError
            return float(raw)
        if typ is str:
            return str(raw)
    except (TypeError, ValueError, OverflowError):  # OverflowError: int("inf")
        raise ConfigError(f"{key}={raw!r} is not valid; expected {describe_type(typ)}") from None
    raise ConfigError(f"{key}: unsupported field type {typ}")


def key_types(cls: type) -> dict[str, Any]:
    """Dotted key -> field type of a config class."""
    return {k: t for k, t, _, _ in iter_keys(cls)}


def unknown_key_error(key: str, known: list[str], hint: str = "") -> ConfigError:
    """'unknown config key' with the closest matches, or ``hint`` when given."""
    near = get_close_matches(key, known, n=3)
    text = hint or (f" Did you mean: {', '.join(near)}?" if near else " Run `harness config` to list every key.")
    return ConfigError(f"unknown config key {key!r}.{text}")


def apply_overrides(cfg: Any, overrides: dict[str, Any]) -> Any:
    """Return a copy of a config tree with dotted keys replaced; unknown keys fail listing close matches."""
    known = key_types(type(cfg))
    for key, raw in overrides.items():
        if key not in known:
            raise unknown_key_error(key, list(known))
        cfg = replace_path(cfg, key.split("."), parse_value(key, known[key], raw))
    return cfg


def replace_path(obj: Any, path: list[str], value: Any) -> Any:
    """``dataclasses.replace`` along a dotted path of nested frozen sections."""
    if len(path) == 1:
        return replace(obj, **{path[0]: value})
    return replace(obj, **{path[0]: replace_path(getattr(obj, path[0]), path[1:], value)})


def parse_set_args(items: list[str]) -> dict[str, str]:
    """``["agent.batch_size=128", ...]`` -> ``{"agent.batch_size": "128"}``; malformed items fail."""
    out: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"--set expects key=value (e.g. agent.batch_size=128), got {item!r}")
        out[key.strip()] = value.strip()
    return out


def flatten(data: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested mapping -> dotted keys (for config files written as tables)."""
    out: dict[str, Any] = {}
    for k, v in data.items():
        key = prefix + k
        if isinstance(v, dict):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


def load_config_file(path: str | Path) -> dict[str, Any]:
    """Read a TOML or JSON config file (nested tables or dotted keys) into dotted overrides."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"config file {str(p)!r} does not exist")
    text = p.read_text()
    try:
        data = json.loads(text) if p.suffix == ".json" else tomllib.loads(text)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as err:
        kind = "JSON" if p.suffix == ".json" else "TOML"
        raise ConfigError(f"config file {str(p)!r} is not valid {kind}: {err}") from None
    return flatten(data)


def to_dict(cfg: Any) -> dict[str, Any]:
    """JSON-ready nested dict (tuples become lists)."""
    return json.loads(json.dumps(dataclasses.asdict(cfg)))


# ----------------------------------------------------------------------------------------------
# Validation helpers (sections call them from their ``validate``)
# ----------------------------------------------------------------------------------------------


def section_prefix(obj: Any) -> str:
    """``"agent."`` for an AgentConfig: the dotted prefix error messages name keys with."""
    name = getattr(type(obj), "SECTION", "")
    return f"{name}." if name else ""


MAX_INT = 10**12
"""The largest integer a config field may hold: 1e12 environment steps are far past any paper budget."""


def check_numbers(obj: Any, prefix: str = "") -> None:
    """Every float field of a config tree is finite (NaN/inf would train to a fake result), every int sane."""
    for f in fields(obj):
        value = getattr(obj, f.name)
        key = prefix + f.name
        if is_dataclass(value):
            check_numbers(value, key + ".")
        elif isinstance(value, float) and not math.isfinite(value):
            raise ConfigError(f"{key} must be a finite number, got {value}")
        elif isinstance(value, int) and not isinstance(value, bool) and abs(value) > MAX_INT:
            raise ConfigError(f"{key} must be at most {MAX_INT:.0e} in magnitude, got {value:.3g}")


def positive(obj: Any, *names: str) -> None:
    """Each named field is > 0."""
    for n in names:
        v = getattr(obj, n)
        if v <= 0:
            raise ConfigError(f"{section_prefix(obj)}{n} must be a positive integer, got {v}")


def non_negative(obj: Any, *names: str) -> None:
    """Each named field is >= 0."""
    for n in names:
        v = getattr(obj, n)
        if v < 0:
            raise ConfigError(f"{section_prefix(obj)}{n} must be >= 0, got {v}")


def in_range(obj: Any, name: str, lo: float, hi: float, low_open: bool = False) -> None:
    """``lo <= value <= hi`` (``lo < value`` with ``low_open``)."""
    v = getattr(obj, name)
    ok = (lo < v if low_open else lo <= v) and v <= hi
    if not ok:
        bracket = "(" if low_open else "["
        raise ConfigError(f"{section_prefix(obj)}{name} must be in {bracket}{lo}, {hi}], got {v}")


def layer_widths(obj: Any, name: str) -> None:
    """A non-empty tuple of positive layer widths."""
    v = getattr(obj, name)
    if not v or any(w <= 0 for w in v):
        raise ConfigError(f"{section_prefix(obj)}{name} must be positive layer widths, e.g. 256,256; got {v}")


def device_name(obj: Any, name: str = "device") -> None:
    """``auto``, ``cpu``, ``cuda`` or ``cuda:N``."""
    v = getattr(obj, name)
    if not (v in ("auto", "cpu", "cuda") or v.startswith("cuda:")):
        raise ConfigError(f"{section_prefix(obj)}{name} must be auto, cpu, cuda or cuda:N; got {v!r}")
