"""Task suites. ``TASKS`` maps ``suite/task`` to a TaskSpec; ``SUITES`` maps a suite to its task names."""

from __future__ import annotations

import harness  # noqa: F401  (GL backend before mujoco)
from harness.registry import Registry, UnknownNameError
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


from tasks import humanoid as _humanoid  # noqa: E402,F401  (registers humanoid)
from tasks import metaworld as _metaworld  # noqa: E402,F401  (registers cw10)
