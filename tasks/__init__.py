"""Task suites. ``TASKS`` maps ``suite/task`` to a TaskSpec; ``SUITES`` maps a suite to its description.

Each suite package exposes ``SUITE`` and ``suite_specs() -> (description, [TaskSpec])``; this module
pulls them into the registries (dm_control style: a new suite is one folder and one line in ``_SUITES``).
"""

from __future__ import annotations

import core  # noqa: F401  (GL backend before mujoco)
from core.registry import Registry, UnknownNameError
from tasks.base import TaskSpec

TASKS: Registry[TaskSpec] = Registry("task")
SUITES: Registry[str] = Registry("suite")


def register_task(spec: TaskSpec) -> TaskSpec:
    """Add a task to ``TASKS`` under ``suite/name``."""
    return TASKS.register(spec.key, spec, spec.description)


def suite_tasks(suite: str) -> list[TaskSpec]:
    """The tasks of a suite in their canonical order; unknown suites name the valid ones."""
    SUITES.get(suite)
    return [TASKS.get(k) for k in TASKS.names() if k.startswith(suite + "/")]


def get_task(suite: str, task: str) -> TaskSpec:
    """Look up one task; the error lists the suite's tasks."""
    SUITES.get(suite)
    key = f"{suite}/{task}"
    if key not in TASKS:
        raise UnknownNameError(f"{suite} task", task, [t.name for t in suite_tasks(suite)])
    return TASKS.get(key)


def _collect() -> None:
    from tasks import humanoid, metaworld

    for suite in (humanoid, metaworld):
        description, specs = suite.suite_specs()
        SUITES.register(suite.SUITE, suite.SUITE, description)
        for spec in specs:
            register_task(spec)


_collect()
