"""What a method registers with: `MethodInfo` (class, config section, variants, title, agent rule, whether it films)
and `MethodRegistry`, whose ``METHODS`` (methods/__init__.py) the runtime and the sweeps read.

`MethodInfo.filming` / `MethodInfo.shape` read a method's static declarations (`RewardMethod.declared_filming`,
`declared_shape`) by importing its class, never building it; ``films`` answers without importing anything.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

from core.registry import Registry, UnknownNameError
from methods.base import AgentSpec, Filming, RewardMethod, RewardShape
from methods.run_view import RunView
from tasks.base import TaskSpec

AgentRule = Callable[[str | None, Any, int], AgentSpec | None]
"""``(variant, method section, n_envs) -> AgentSpec | None``: which agent a variant trains, if not ``agent.name``."""


@dataclass(frozen=True)
class MethodInfo:
    """A method's registration: everything the runtime and the sweeps need to know about it."""

    name: str
    target: type[RewardMethod] | str
    """The RewardMethod class or its ``module:Class`` path, imported on first use of `cls` (a listing imports none)."""
    config: type | None = None
    """Its config section (a frozen dataclass whose ``SECTION`` names the dotted prefix), or None."""
    variants: tuple[str, ...] = ()
    """Its named variants (ablations)."""
    title: str = ""
    """Its column title in report tables (``MVR``, ``VLM-RM``)."""
    description: str = ""
    """One line for ``harness list methods``."""
    agent: AgentRule | None = None
    """Which agent a variant trains when not the run's ``agent.name`` (RoboCLIP original: PPO)."""
    order: int = 0
    """Registration order: the column order of report tables."""
    presets: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Variant -> the config values it sets (dotted keys), applied after the agent preset and before the budget
    preset, the config file and ``--set``, so config.json records what the variant ran with."""
    films: bool = False
    """Whether the method films (some run of it declares a `Filming`), stated at registration so that a listing
    knows without importing its class; False promises `filming` is None for every run (checked when asked)."""

    @property
    def cls(self) -> type[RewardMethod]:
        """The RewardMethod class, built as ``cls(cfg, task)`` (imported now when registered by path)."""
        if not isinstance(self.target, str):
            return self.target
        module, _, attr = self.target.partition(":")
        return getattr(importlib.import_module(module), attr)

    def filming(self, cfg: RunView, task: TaskSpec) -> Filming | None:
        """What the method films in run ``cfg`` of ``task`` (`RewardMethod.declared_filming`: its class is imported,
        not built). Fails when a method registered with ``films=False`` declares a `Filming`."""
        filming = self.cls.declared_filming(cfg, task)
        if filming is not None and not self.films:
            raise ValueError(f"method {self.name!r} declares filming ({filming.backbone} from "
                             f"{', '.join(filming.views)}) but is registered with films=False")
        return filming

    def shape(self, cfg: RunView, task: TaskSpec) -> RewardShape:
        """How the method's rewards reach the agent in run ``cfg`` of ``task`` (`RewardMethod.declared_shape`: its
        class is imported, not built)."""
        return self.cls.declared_shape(cfg, task)

    def preset(self, variant: str | None) -> dict[str, Any]:
        """The config values ``variant`` sets ({} for none)."""
        return dict(self.presets.get(variant, {})) if variant is not None else {}

    @property
    def section(self) -> str | None:
        """The config section's key prefix (``mvr``), or None."""
        return None if self.config is None else str(self.config.SECTION)  # type: ignore[attr-defined]

    def check_variant(self, variant: str | None) -> None:
        """Fail naming the valid variants when ``variant`` is not one of this method's."""
        if variant is not None and variant not in self.variants:
            raise UnknownNameError(f"variant of method {self.name!r}", variant, list(self.variants),
                                   plural=f"variants of method {self.name!r}")

    def agent_spec(self, variant: str | None, section: Any, n_envs: int) -> AgentSpec | None:
        """The agent this variant trains instead of ``agent.name``, or None."""
        return None if self.agent is None else self.agent(variant, section, n_envs)


class MethodRegistry(Registry[MethodInfo]):
    """``METHODS``: name -> `MethodInfo`, registered with the method's class and metadata."""

    def __init__(self) -> None:
        super().__init__("method")

    def register(self, name: str, cls: type[RewardMethod] | str, description: str = "", *,  # type: ignore[override]
                 config: type | None = None, variants: tuple[str, ...] = (), title: str = "",
                 agent: AgentRule | None = None, presets: dict[str, dict[str, Any]] | None = None,
                 films: bool = False) -> MethodInfo:
        """Register a method (its class, or its ``module:Class`` path to import on first use) with its config
        section, variants (and the config values some of them set), report title, agent rule and whether it films."""
        if config is not None and not getattr(config, "SECTION", ""):
            raise ValueError(f"method {name!r}: config class {config.__name__} needs a SECTION class variable")
        unknown = sorted(set(presets or {}) - set(variants))
        if unknown:
            raise ValueError(f"method {name!r}: presets for {unknown}, which are not among its variants {variants}")
        info = MethodInfo(name, cls, config, tuple(variants), title or name, description, agent, order=len(self),
                          presets={k: dict(v) for k, v in (presets or {}).items()}, films=films)
        super().register(name, info, description)
        return info

    def unregister(self, name: str) -> None:
        """Remove a registration (tests that register a toy method clean up with this)."""
        self.remove(name)

    def info(self, name: str) -> MethodInfo:
        """The registration of ``name``; unknown names fail listing the registered ones."""
        return self.get(name)

    def infos(self) -> Iterator[MethodInfo]:
        """Every registration, in registration order."""
        return (e.obj for e in self.entries())
