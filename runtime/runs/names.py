"""Where a run lives: its directory and its report column name."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from runtime.config import RunConfig

LABEL_SEP = "+"
"""Joins a method's variant and a sweep label in a run's column name (``views-2+w=0.5``, ``default+agent=sac``)."""


def column_name(variant: str | None, label: str | None) -> str | None:
    """The directory (and report column) name of a variant with a sweep label: ``views-2+w=0.5``, ``default+w=1``.

    The variant is the method's own (methods see only it); the label only names a swept config difference
    (w, the agent, the backbone) that the config values make, so the two runs get separate directories.
    """
    if not label:
        return variant
    return f"{variant or 'default'}{LABEL_SEP}{label}"


def run_dir(cfg: RunConfig) -> Path:
    """The directory of a run: ``<out>/<suite>/<task>/<method>[/<variant>[+<label>]]/seed<k>``."""
    column = column_name(cfg.variant, cfg.label)
    parts = [cfg.suite, cfg.task, cfg.method] + ([column] if column else []) + [f"seed{cfg.seed}"]
    return Path(cfg.out).joinpath(*parts)
