"""Resolving a run's config: defaults <- agent preset <- variant preset <- budget preset <- config file <-
``--set key=value``, validated; the inverse of `to_dict` for a stored config; the dotted keys ``harness config``
lists."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

from core.config import (
    ConfigError,
    apply_overrides,
    flatten,
    iter_keys,
    load_config_file,
    unknown_key_error,
)
from core.config_sections import SECTIONS
from core.identity_fields import identity_rules
from core.registry import UnknownNameError
from methods import METHODS
from runtime.agent_kinds import AGENTS
from runtime.config.run import RunConfig, default_config

BUDGETS = ("paper", "smoke", "custom")
"""``budget`` choices: the task's paper budget, `SMOKE_PRESET`, or ``steps`` given."""


def all_keys() -> list[tuple[str, Any, Any, str]]:
    """Every dotted key: the run's, the registered suites' and backbones' sections, then each registered method's
    section (what ``harness config`` lists)."""
    out = iter_keys(RunConfig)
    for entry in SECTIONS.entries():
        out.extend(iter_keys(entry.obj.config, f"{entry.name}."))
    for info in METHODS.infos():
        if info.config is not None:
            out.extend(iter_keys(info.config, f"{info.section}."))
    return out


def section_owner(key: str) -> str | None:
    """The registered method whose own config section holds ``key`` (``<section>.<field>``), or None."""
    head = key.split(".", 1)[0] if "." in key else ""
    return next((info.name for info in METHODS.infos() if info.section and info.section == head), None)


def apply_run_overrides(cfg: RunConfig, overrides: dict[str, Any]) -> RunConfig:
    """`apply_overrides` reading a moved field's old key as the field (``env.h1_model`` -> ``humanoid.h1_model``),
    whose error for another method's key names that method."""
    cls: type = type(cfg)
    overrides = identity_rules(cls).canonical(overrides)
    known = {k for k, _, _, _ in iter_keys(type(cfg))}
    for key in overrides:
        if key not in known:
            owner = section_owner(key)
            if owner is not None:
                raise unknown_key_error(key, list(known), f" It belongs to method {owner!r}'s section; this run's "
                                                          f"method is {cfg.method!r} (--method {owner} to use it).")
    return apply_overrides(cfg, overrides)


SMOKE_PRESET: dict[str, Any] = {
    "steps": 4_000,
    "agent.learning_starts": 1_000,
    "eval.every": 2_000,
    "eval.episodes": 2,
    "checkpoint.every": 2_000,
}
"""The ``budget=smoke`` preset: applied after the defaults and the agent preset, before the file and ``--set``."""


def resolve_config(
    overrides: dict[str, Any] | None = None, config_file: str | Path | None = None, paper_budget: int | None = None
) -> RunConfig:
    """Defaults <- agent preset <- variant preset <- budget preset <- file <- overrides, validated.
    ``paper_budget`` fills ``steps``."""
    merged: dict[str, Any] = {}
    if config_file is not None:
        merged.update(load_config_file(config_file))
    merged.update(overrides or {})
    method = str(merged.get("method", RunConfig.method))
    try:
        cfg = default_config(method)
    except UnknownNameError as err:
        raise ConfigError(f"method={method!r}: {err}") from None
    agent_name = merged.get("agent.name", cfg.agent.name)
    if isinstance(agent_name, str) and agent_name in AGENTS:  # a bad name fails below, listing the choices
        cfg = apply_overrides(cfg, {f"agent.{k}": v for k, v in AGENTS.get(agent_name).preset.items()})
    variant = merged.get("variant", cfg.variant)
    preset = METHODS.info(method).preset(variant) if isinstance(variant, str) else {}
    if preset:  # a bad variant has none, and fails in validate, listing the choices
        cfg = apply_overrides(cfg, preset)
    budget = merged.get("budget", cfg.budget)
    if budget not in BUDGETS:
        raise ConfigError(f"budget={budget!r} is not valid; choose one of: {', '.join(BUDGETS)}")
    if budget == "smoke":
        cfg = apply_overrides(cfg, SMOKE_PRESET)
    cfg = apply_run_overrides(cfg, {k: v for k, v in merged.items() if k != "method"})
    if "steps" in merged and merged["steps"] is not None and budget == "paper" and "budget" not in merged:
        cfg = replace(cfg, budget="custom")
    if cfg.steps is None:
        if cfg.budget == "custom":
            raise ConfigError("budget=custom needs steps (e.g. --steps 100000)")
        if paper_budget is not None:
            cfg = replace(cfg, steps=paper_budget)
    cfg.validate()
    return cfg


def from_dict(data: dict[str, Any]) -> RunConfig:
    """Inverse of `to_dict`, validating every value (used when resuming from config.json)."""
    flat = flatten(data)
    method = str(flat.pop("method", RunConfig.method))
    return apply_run_overrides(default_config(method), flat)
