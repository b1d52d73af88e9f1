"""Whether and when a config field enters a run's identity, declared on the field itself (dataclass ``metadata``).

``x: int = field(default=8, metadata=ALWAYS)``: at every value (the fields run ids have always held);
``metadata=NEVER``: at no value (output, logging, paths whose content is checked separately);
``metadata=since(v)``: only away from ``v``, the behaviour before the field existed; ``since(v, when=(key, value))``
and ``only_when(key[, value])`` add a condition on another key (``value`` left out: any non-empty value). On a
section field the declaration covers every key under it (NEVER, or a condition). A field with no declaration enters
only away from its default, so a newly added field leaves every existing run id unchanged while it is at it.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import MISSING, dataclass, field, fields, is_dataclass
from functools import cache, cached_property
from types import MappingProxyType
from typing import Any, Literal

from core.config import type_hints

IDENTITY = "identity"
"""The ``metadata`` key of a field's `Identity`."""
MOVED_FROM = "moved_from"
"""The ``metadata`` key of the dotted key a moved field had before (`moved`)."""


class _Sentinel:
    """A marker value, named in its repr."""

    def __init__(self, name: str) -> None:
        self.name = name

    def __repr__(self) -> str:
        return self.name


SET: Any = _Sentinel("SET")
"""A condition's value meaning "any non-empty value" (``obs.visual`` set)."""
DEFAULT: Any = _Sentinel("DEFAULT")
"""A legacy value meaning "the field's default" (the rule of an undeclared field)."""


@dataclass(frozen=True)
class Identity:
    """How a key enters a run's identity: ``always``, ``never`` or ``away`` from ``legacy``, and only where every
    ``when`` condition (key, value) holds in the run's flat config."""

    enters: Literal["always", "never", "away"] = "away"
    legacy: Any = DEFAULT
    when: tuple[tuple[str, Any], ...] = ()

    def admits(self, value: Any, flat: Mapping[str, Any]) -> bool:
        """Whether a key holding ``value`` (a JSON value) enters the identity of the run whose config is ``flat``."""
        if self.enters == "never":
            return False
        if not all(bool(flat.get(key)) if want is SET else flat.get(key) == want for key, want in self.when):
            return False
        return self.enters == "always" or value != self.legacy


def _declare(rule: Identity) -> Mapping[str, Identity]:
    """A read-only field ``metadata`` mapping holding ``rule``."""
    return MappingProxyType({IDENTITY: rule})


ALWAYS = _declare(Identity("always"))
"""Enters at every value: the fields a run's id held at their defaults before this declaration existed."""
NEVER = _declare(Identity("never"))
"""Never enters: where output goes, how it is logged, paths whose content is checked on its own."""


def since(legacy: Any, when: tuple[str, Any] | None = None) -> Mapping[str, Identity]:
    """Enters only away from ``legacy`` (the behaviour before the field existed), and only where ``when`` holds."""
    return _declare(Identity("away", _as_json(legacy), (when,) if when else ()))


def only_when(key: str, value: Any = SET) -> Mapping[str, Identity]:
    """Enters (at every value) only where the config's ``key`` holds ``value`` (left out: is non-empty)."""
    return _declare(Identity("always", when=((key, value),)))


def moved(old_key: str, rule: Mapping[str, Identity]) -> Mapping[str, Any]:
    """A field moved from ``old_key``: it enters a run's identity under ``old_key`` with ``rule`` (ALWAYS, since(...)),
    so every id holds; configs, ``--set`` and stored configs that name ``old_key`` are read as this field."""
    return MappingProxyType({**rule, MOVED_FROM: old_key})


def _as_json(value: Any) -> Any:
    """``value`` as it reads in a stored config (tuples become lists), which is what a rule compares with."""
    return value if value is DEFAULT else json.loads(json.dumps(value))


def declared(f: Any) -> Identity | None:
    """The `Identity` a dataclass field declares, or None."""
    rule = f.metadata.get(IDENTITY)
    return rule if isinstance(rule, Identity) else None


def _default(f: Any) -> Any:
    """A field's default value (its factory's product for a ``default_factory``)."""
    return f.default_factory() if f.default is MISSING and f.default_factory is not MISSING else f.default


@dataclass(frozen=True)
class IdentityRules:
    """The resolved rule of every key of a config class (``keys``), of every section (``sections``: prefix with its
    dot -> the rule its keys inherit) and the keys no declaration covers (``undeclared``)."""

    keys: Mapping[str, Identity]
    sections: Mapping[str, Identity]
    undeclared: tuple[str, ...]
    old_keys: Mapping[str, str] = field(default_factory=lambda: MappingProxyType({}))
    """A moved field's key -> the key it enters the identity under (its old one, `moved`)."""

    @cached_property
    def new_keys(self) -> dict[str, str]:
        """Old key -> the moved field's key today (how a config naming the old key is read)."""
        return {old: new for new, old in self.old_keys.items()}

    def canonical(self, flat: Mapping[str, Any]) -> dict[str, Any]:
        """A flat config with every old key of a moved field renamed to its key today (today's key wins a tie)."""
        new = self.new_keys
        return {new.get(k, k): v for k, v in flat.items() if not (k in new and new[k] in flat)}

    def rule(self, key: str) -> Identity:
        """A key's rule; a key no field holds (a stored config's older key) enters as it always did: at every value,
        under the conditions of the deepest section around it."""
        if key in self.keys:
            return self.keys[key]
        prefix = max((p for p in self.sections if key.startswith(p)), key=len, default=None)
        return Identity("always") if prefix is None else _nest(self.sections[prefix], Identity("always"))

    def select(self, flat: Mapping[str, Any]) -> dict[str, Any]:
        """The keys of a flat config (today's keys or old ones) that enter its identity, under the key each entered
        with before any move, sorted."""
        flat = self.canonical(flat)
        chosen = {self.old_keys.get(k, k): v for k, v in flat.items() if self.rule(k).admits(v, flat)}
        return dict(sorted(chosen.items()))


def _nest(outer: Identity, inner: Identity) -> Identity:
    """``inner`` under a section declared ``outer``: never if the section never enters, with both conditions."""
    enters = "never" if outer.enters == "never" else inner.enters
    return Identity(enters, inner.legacy, outer.when + inner.when)


@cache
def identity_rules(cls: type) -> IdentityRules:
    """Every dotted key of config class ``cls`` with its rule: its declaration, nested in its sections'; an
    undeclared key enters only away from its default."""
    keys: dict[str, Identity] = {}
    sections: dict[str, Identity] = {}
    undeclared: list[str] = []
    old_keys: dict[str, str] = {}

    def walk(klass: type, prefix: str, outer: Identity) -> None:
        hints = type_hints(klass)
        for f in fields(klass):
            own = declared(f)
            key = prefix + f.name
            if is_dataclass(hints[f.name]):
                sections[key + "."] = inner = outer if own is None else _nest(outer, own)
                walk(hints[f.name], key + ".", inner)
                continue
            if own is None and outer.enters != "never":
                undeclared.append(key)
            if MOVED_FROM in f.metadata:
                old_keys[key] = str(f.metadata[MOVED_FROM])
            rule = own or Identity("away")
            if rule.legacy is DEFAULT:  # a field without a default (none yet) is always set, so always enters
                value = _default(f)
                rule = Identity("always", when=rule.when) if value is MISSING else \
                    Identity(rule.enters, _as_json(value), rule.when)
            keys[key] = _nest(outer, rule)

    walk(cls, "", Identity("always"))
    return IdentityRules(MappingProxyType(keys), MappingProxyType(sections), tuple(undeclared),
                         MappingProxyType(old_keys))
