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
import tempfile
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
        if isinstance(typ, type) and is_dataclass(typ):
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


def _as_int(raw: Any) -> int:
    """An int from an int, an integral float (``1e6`` in TOML) or text (``1_000``, ``1e4``); a bool is no int."""
    if isinstance(raw, bool):
        raise ValueError
    if isinstance(raw, int):
        return raw
    if isinstance(raw, float):
        if not raw.is_integer():
            raise ValueError
        return int(raw)
    if isinstance(raw, str):
        text = raw.strip().replace("_", "")
        try:
            return int(text)
        except ValueError:
            return _as_int(float(text))
    raise TypeError


def parse_value(key: str, typ: Any, raw: Any) -> Any:
    """Convert a CLI string or a file value to the field's type; fail naming the key and valid values.

    File values must have the field's kind: a number or text for a number, text or a number for text, a bool
    (or its spelling) for a bool; a list only where a list belongs, and never a bool where a number belongs.
    """
    origin = get_origin(typ)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in get_args(typ) if a is not type(None)]
        if raw is None or (isinstance(raw, str) and raw.lower() in ("none", "null", "")):
            return None
        return parse_value(key, args[0], raw)
    if origin is Literal:
        choices = get_args(typ)
        if not isinstance(raw, str | int | float) or raw not in choices:
            raise ConfigError(f"{key}={raw!r} is not valid; choose one of: {', '.join(map(str, choices))}")
        return raw
    try:
        if origin is tuple:
            if isinstance(raw, str):
                items: Any = [s for s in raw.replace(" ", "").split(",") if s]
            elif isinstance(raw, list | tuple):
                items = raw
            else:
                raise TypeError
            if get_args(typ)[0] is str:
                if not all(isinstance(x, str) for x in items):
                    raise TypeError
                return tuple(items)
            return tuple(_as_int(x) for x in items)
        if typ is bool:
            if isinstance(raw, bool):
                return raw
            if not isinstance(raw, str):
                raise TypeError
            low = raw.strip().lower()
            if low in ("1", "true", "yes", "on"):
                return True
            if low in ("0", "false", "no", "off"):
                return False
            raise ValueError
        if typ is int:
            return _as_int(raw)
        if typ is float:
            if isinstance(raw, bool) or not isinstance(raw, int | float | str):
                raise TypeError
            return float(raw)
        if typ is str:
            if isinstance(raw, bool) or not isinstance(raw, str | int | float):
                raise TypeError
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


JSON_KINDS = {list: "an array", type(None): "null", str: "a string", bool: "a boolean", int: "a number",
              float: "a number"}


def read_config_file(path: str | Path, what: str = "config file") -> dict[str, Any]:
    """The top-level table of a TOML or JSON file (``.json``: JSON, ``.toml``: TOML); every problem with the file
    (missing, a directory, another suffix, unreadable, not text, not parseable, not a table) is one ConfigError
    naming ``what`` and the file."""
    p = Path(path).expanduser()
    name = repr(str(p))
    if p.is_dir():
        raise ConfigError(f"{what} {name} is a directory; expected a .toml or .json file")
    if not p.is_file():
        raise ConfigError(f"{what} {name} does not exist")
    kind = {".json": "JSON", ".toml": "TOML"}.get(p.suffix.lower())
    if kind is None:
        raise ConfigError(f"{what} {name} is neither .toml nor .json; name it *.toml (TOML) or *.json (JSON)")
    try:
        raw = p.read_bytes()
    except OSError as err:
        raise ConfigError(f"{what} {name} cannot be read: {err.strerror or err}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ConfigError(f"{what} {name} is not a {kind} text file: byte {err.start} is not UTF-8 text "
                          f"(a binary file?)") from None
    try:
        data = json.loads(text) if kind == "JSON" else tomllib.loads(text)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as err:
        raise ConfigError(f"{what} {name} is not valid {kind}: {err}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{what} {name} must hold a table of keys (a JSON object), not "
                          f"{JSON_KINDS.get(type(data), type(data).__name__)}")
    return data


def load_config_file(path: str | Path) -> dict[str, Any]:
    """Read a TOML or JSON config file (nested tables or dotted keys) into dotted overrides."""
    return flatten(read_config_file(path, "config file"))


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
"""The largest magnitude a numeric config field may hold: 1e12 environment steps are far past any paper budget."""
MAX_SIZE = 10**8
"""The largest capacity of a buffer or dataset in rows (the paper's replay buffer holds 1e6)."""
MAX_BATCH = 1 << 20
"""The largest batch of a gradient step or an encoding pass."""
MAX_WIDTH = 1 << 14
"""The largest hidden width of a network layer."""


def check_numbers(obj: Any, prefix: str = "") -> None:
    """Every float field of a config tree is finite (NaN/inf would train to a fake result), every number sane
    (at most `MAX_INT` in magnitude: a weight of 1e300 overflows rewards as surely as an infinite one)."""
    for f in fields(obj):
        value = getattr(obj, f.name)
        key = prefix + f.name
        if is_dataclass(value):
            check_numbers(value, key + ".")
        elif isinstance(value, float) and not math.isfinite(value):
            raise ConfigError(f"{key} must be a finite number, got {value}")
        elif isinstance(value, int | float) and not isinstance(value, bool) and abs(value) > MAX_INT:
            raise ConfigError(f"{key} must be at most {MAX_INT:.0e} in magnitude, got {value:.3g}")


def positive(obj: Any, *names: str) -> None:
    """Each named field is > 0."""
    for n in names:
        v = getattr(obj, n)
        if v <= 0:
            raise ConfigError(f"{section_prefix(obj)}{n} must be a positive integer, got {v}")


def positive_number(obj: Any, *names: str) -> None:
    """Each named (float) field is > 0."""
    for n in names:
        v = getattr(obj, n)
        if v <= 0:
            raise ConfigError(f"{section_prefix(obj)}{n} must be > 0, got {v}")


def at_most(obj: Any, hi: int, *names: str) -> None:
    """Each named field is <= ``hi`` (a sane bound: a typo of a few zeros would hang or exhaust memory)."""
    for n in names:
        v = getattr(obj, n)
        if v > hi:
            raise ConfigError(f"{section_prefix(obj)}{n} must be at most {hi:,}, got {v:,}")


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


def layer_widths(obj: Any, name: str, example: str = "256,256") -> None:
    """A non-empty tuple of at most 16 positive layer widths, each at most `MAX_WIDTH`."""
    v = getattr(obj, name)
    if not v or any(w <= 0 for w in v):
        raise ConfigError(f"{section_prefix(obj)}{name} must be positive layer widths, e.g. {example}; got {v}")
    if len(v) > 16 or max(v) > MAX_WIDTH:
        raise ConfigError(f"{section_prefix(obj)}{name} must be at most 16 layers of at most {MAX_WIDTH:,} units, "
                          f"got {v}")


def device_name(obj: Any, name: str = "device") -> None:
    """``auto``, ``cpu``, ``cuda`` or ``cuda:N``."""
    v = getattr(obj, name)
    if not (v in ("auto", "cpu", "cuda") or (v.startswith("cuda:") and v[5:].isdigit())):
        raise ConfigError(f"{section_prefix(obj)}{name} must be auto, cpu, cuda or cuda:N; got {v!r}")


def writable_dir(key: str, path: str) -> None:
    """``path`` is, or can be made, a directory this process writes in: not a file, not under a file, writable.

    Nothing is created: the nearest existing folder is probed with an anonymous temporary file.
    """
    if not str(path).strip():
        raise ConfigError(f"{key} must be a directory path, got {path!r}")
    p = Path(path).expanduser()
    if p.exists() and not p.is_dir():
        raise ConfigError(f"{key}={path!r} is a file, not a directory")
    base = p.absolute()
    while not base.exists() and base != base.parent:
        base = base.parent
    if not base.is_dir():
        raise ConfigError(f"{key}={path!r} is under a file ({str(base)!r}), so no directory can be made there")
    try:
        with tempfile.TemporaryFile(dir=base):
            pass
    except OSError as err:
        raise ConfigError(f"{key}={path!r} is not writable: cannot create files in {str(base)!r} "
                          f"({err.strerror or err})") from None
