"""One small name -> entry registry for tasks, methods, backbones and agents; failed lookups say what exists."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from difflib import get_close_matches
from typing import Generic, TypeVar

T = TypeVar("T")


class UnknownNameError(KeyError):
    """A registry lookup with a name that is not registered; the message lists what exists."""

    def __init__(self, kind: str, name: str, choices: list[str], plural: str | None = None) -> None:
        near = near_name(name, choices)
        hint = f" Did you mean {near!r}?" if near else ""
        self.kind, self.name, self.choices = kind, name, choices
        many = plural or plural_of(kind)
        super().__init__(f"unknown {kind} {name!r}; valid {many}: {', '.join(choices) or '(none)'}.{hint}")

    def __str__(self) -> str:  # KeyError quotes its message; we want it plain
        return str(self.args[0])


def near_name(name: str, choices: Iterable[str]) -> str | None:
    """The choice closest to a misspelt ``name`` (difflib, similarity >= 0.6), or None: the "did you mean"."""
    near = get_close_matches(name, list(choices), n=1)
    return near[0] if near else None


def plural_of(noun: str) -> str:
    """English plural of a registry kind: task -> tasks, weights -> weights, suite task -> suite tasks."""
    return noun if noun.endswith("s") else noun + "s"


@dataclass(frozen=True)
class Entry(Generic[T]):
    """A registered item: its name, the object (a factory or a spec) and a one-line description."""

    name: str
    obj: T
    description: str


class Registry(Generic[T]):
    """An ordered name -> object map whose failed lookups name the valid choices."""

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self._entries: dict[str, Entry[T]] = {}

    def register(self, name: str, obj: T, description: str = "") -> T:
        if name in self._entries:
            raise ValueError(f"{self.kind} {name!r} is already registered")
        self._entries[name] = Entry(name, obj, description)
        return obj

    def remove(self, name: str) -> None:
        """Drop a registration (one a test or a user's package made at run time); unknown names list the valid ones."""
        self.get(name)
        del self._entries[name]

    def decorator(self, name: str, description: str = "") -> Callable[[T], T]:
        """`@registry.decorator("name", "what it is")` registers the decorated object."""
        return lambda obj: self.register(name, obj, description)

    def get(self, name: str) -> T:
        try:
            return self._entries[name].obj
        except KeyError:
            raise UnknownNameError(self.kind, name, self.names()) from None

    def entry(self, name: str) -> Entry[T]:
        self.get(name)
        return self._entries[name]

    def names(self) -> list[str]:
        return list(self._entries)

    def entries(self) -> list[Entry[T]]:
        return list(self._entries.values())

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    def __iter__(self) -> Iterator[str]:
        return iter(self._entries)

    def __len__(self) -> int:
        return len(self._entries)
