"""The nine HumanoidBench-style tasks on Unitree H1 (the ``humanoid`` suite).

`suite_specs` gives the suite's description and TaskSpecs, which ``tasks`` collects into its registry
(pulled, not pushed on import), and registers the gymnasium ids ``mvr/h1-<task>-v0``. No MuJoCo model is
built here: ``make_env`` compiles (once per process) on demand.
"""

from __future__ import annotations

from functools import partial

import gymnasium
import mujoco

from tasks.base import TaskSpec
from tasks.humanoid.cameras import humanoid_rig
from tasks.humanoid.catalog import (
    ACTION_DIM,
    EPISODE_STEPS,
    MAX_RETURN,
    PAPER_BUDGET,
    TABLE_ORDER,
    TASK_NAMES,
    TASK_TABLE,
    check_task,
    task_group,
    task_title,
)
from tasks.humanoid.progress import progress_fn

SUITE = "humanoid"
ENV_VERSION = f"mvr humanoid h1 v0, mujoco {mujoco.__version__}"
ENTRY_POINT = "tasks.humanoid.env:H1Env"


def gym_id(task: str) -> str:
    """The gymnasium id of a task, e.g. ``mvr/h1-walk-v0``."""
    return f"mvr/h1-{check_task(task).name}-v0"


def make_env(task: str, seed: int, render: bool = False) -> gymnasium.Env:
    """A seeded ``H1Env`` of ``task``; ``render=True`` gives it ``render_mode='rgb_array'``."""
    from tasks.humanoid.env import make_env as _make

    return _make(task, seed, render)


DESCRIPTION = "Nine HumanoidBench-style Unitree H1 tasks (h1, no hands), return metric"


def suite_specs() -> tuple[str, list[TaskSpec]]:
    """(suite description, its TaskSpecs in canonical order); also registers the gymnasium ids."""
    rig = humanoid_rig()
    specs = []
    for info in TASK_TABLE:
        specs.append(TaskSpec(
            suite=SUITE, name=info.name, make_env=partial(make_env, info.name), prompt=info.prompt,
            camera_rig=rig, metric="return", episode_steps=EPISODE_STEPS, paper_budget=PAPER_BUDGET,
            obs_dim=info.obs_dim, action_dim=ACTION_DIM, success_bar=info.success_bar, max_return=MAX_RETURN,
            description=info.description, env_version=ENV_VERSION, progress=progress_fn(info.name),
            extra={"gym_id": gym_id(info.name), "humanoidbench_id": f"h1-{info.name}-v0"},
            title=task_title(info.name), domain="humanoid", group=task_group(info.name),
            order=TABLE_ORDER.index(info.name),
        ))
        if gym_id(info.name) not in gymnasium.registry:  # re-import (e.g. importlib.reload) must not re-register
            gymnasium.register(id=gym_id(info.name), entry_point=ENTRY_POINT, kwargs={"task": info.name},
                               max_episode_steps=EPISODE_STEPS)
    return DESCRIPTION, specs


__all__ = ["ENV_VERSION", "SUITE", "TASK_NAMES", "gym_id", "make_env", "suite_specs"]
