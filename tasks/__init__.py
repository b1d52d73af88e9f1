"""Task suites. ``SUITES`` maps a suite name to its `Suite` registration; ``TASKS`` maps ``suite/task`` to a TaskSpec.

Each suite package exposes ``SUITE`` (its `Suite`: tasks, config section, metric, baseline prompt, probe kit);
this module registers the built-in ones (dm_control style: a new suite is one folder and one registration).
`register_suite` adds another at run time (a user's package, a test's toy suite); its config section joins every
run's config (``runtime.config.config_class``). ``MVR_HARNESS_PLUGINS`` (comma-separated module names) names the
modules that register such suites (or backbones, methods): they are imported here, after the built-in suites, so
every process the harness starts (sweep workers, probe workers) sees them.
"""

from __future__ import annotations

import importlib
import os

import core  # noqa: F401  (GL backend before mujoco)
from core.config_sections import SECTIONS, register_section
from core.registry import Registry, UnknownNameError
from tasks.base import TaskSpec
from tasks.suite import ProbeKit, ProbeRecipe, Suite

TASKS: Registry[TaskSpec] = Registry("task")
SUITES: Registry[Suite] = Registry("suite")


def register_suite(suite: Suite) -> Suite:
    """Register a suite, its tasks (``suite/name``) and its config section (owned by ``suite <name>``)."""
    if suite.name in SUITES:
        raise ValueError(f"suite {suite.name!r} is already registered")
    if suite.config is not None:
        register_section(suite.config, f"suite {suite.name!r}", f"options of suite {suite.name}")
    SUITES.register(suite.name, suite, suite.description)
    for spec in suite.tasks:
        TASKS.register(spec.key, spec, spec.description)
    return suite


def unregister_suite(name: str) -> None:
    """Remove a suite registered at run time (a test's toy suite), with its tasks and config section."""
    suite = SUITES.get(name)
    for spec in suite.tasks:
        TASKS.remove(spec.key)
    if suite.section:
        SECTIONS.remove(suite.section)
    SUITES.remove(name)


def get_suite(name: str) -> Suite:
    """A suite's registration; unknown names list the registered suites."""
    return SUITES.get(name)


def suite_tasks(suite: str) -> list[TaskSpec]:
    """The tasks of a suite in their canonical order; unknown suites name the valid ones."""
    return list(SUITES.get(suite).tasks)


def get_task(suite: str, task: str) -> TaskSpec:
    """Look up one task; the error lists the suite's tasks."""
    SUITES.get(suite)
    key = f"{suite}/{task}"
    if key not in TASKS:
        raise UnknownNameError(f"{suite} task", task, [t.name for t in suite_tasks(suite)])
    return TASKS.get(key)


def _collect() -> None:
    from tasks import humanoid, metaworld

    for package in (humanoid, metaworld):
        register_suite(package.SUITE)


PLUGINS_ENV = "MVR_HARNESS_PLUGINS"
"""Environment variable: comma-separated modules to import after the built-in suites (they register their own)."""


class PluginError(ImportError):
    """A module ``MVR_HARNESS_PLUGINS`` names does not import; the message names it and the variable."""


def load_plugins() -> list[str]:
    """Import every module ``$MVR_HARNESS_PLUGINS`` names (once each: Python caches modules); their names."""
    names = [n.strip() for n in os.environ.get(PLUGINS_ENV, "").split(",") if n.strip()]
    for name in names:
        try:
            importlib.import_module(name)
        except ImportError as err:
            raise PluginError(f"{PLUGINS_ENV}={os.environ[PLUGINS_ENV]!r}: module {name!r} does not import "
                              f"({type(err).__name__}: {err}); check the name and that it is on PYTHONPATH") from None
    return names


_collect()
load_plugins()

__all__ = ["PLUGINS_ENV", "SUITES", "TASKS", "PluginError", "ProbeKit", "ProbeRecipe", "Suite", "TaskSpec", "get_suite",
           "get_task", "load_plugins", "register_suite", "suite_tasks", "unregister_suite"]
