"""Checks of a resolved config against this machine and the run's task, made where a run is built rather than in
`RunConfig.validate` (a sweep may plan runs for another machine): devices and camera views."""

from __future__ import annotations

from dataclasses import fields, is_dataclass
from typing import Any

from core.config import ConfigError
from runtime.config.run import RunConfig

VIEW_FIELDS = ("view", "views")
"""Method-section fields that name camera views of the task's rig (a str or a tuple of them)."""


def check_views(cfg: RunConfig, task: Any) -> None:
    """Every view the run's method section names (``<section>.view``/``.views``) exists in the task's rig; else a
    ConfigError naming the key and the rig's views, before anything is built (``obs.visual``'s view is checked
    where the observation layer is configured)."""
    names = task.camera_rig.names()
    named: list[tuple[str, str]] = []
    section = cfg.method_info.section
    if section and (m := cfg.method_config) is not None:
        for f in fields(m):
            if f.name in VIEW_FIELDS:
                value = getattr(m, f.name)
                named += [(f"{section}.{f.name}", v) for v in ((value,) if isinstance(value, str) else value) if v]
    for key, view in named:
        if view not in names:
            raise ConfigError(f"{key}: unknown view {view!r} for {task.key}; its rig has: {', '.join(names)}")


def check_devices(cfg: RunConfig) -> None:
    """Every ``device`` field of ``cfg`` (``vlm.device``, a method's) exists on this machine; else a ConfigError.

    Not part of `RunConfig.validate`: a sweep may plan GPU runs on a machine without one (Ray); `train` calls it
    before a run directory is made.
    """
    from core.devices import check_device

    for f in fields(cfg):
        section = getattr(cfg, f.name)
        device = getattr(section, "device", None)
        if is_dataclass(section) and isinstance(device, str):
            check_device(f"{f.name}.device", device)
