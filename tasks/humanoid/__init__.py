"""The ten HumanoidBench-style tasks on Unitree H1 (the ``humanoid`` suite): Table 1's nine and pole.

``SUITE`` is the suite's registration (`tasks.suite.Suite`: tasks, the ``humanoid`` config section, the return
metric, VLM-RM's baseline prompt, the probe's pose hold), which ``tasks`` registers; building it registers the
gymnasium ids ``mvr/h1-<task>-v0``. No MuJoCo model is built here: ``make_env`` compiles (once per process) on
demand.
"""

from __future__ import annotations

from dataclasses import replace
from functools import partial
from typing import Any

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
from tasks.humanoid.config import HumanoidConfig
from tasks.humanoid.probe import PROBE_KIT
from tasks.humanoid.progress import progress_fn
from tasks.humanoid.robot import DEFAULT_H1_MODEL, ankle_mesh_path, check_h1_model
from tasks.suite import Suite

NAME = "humanoid"
ENV_VERSIONS = {
    "humanoidbench": f"mvr humanoid h1 humanoidbench-h1_pos v1, mujoco {mujoco.__version__}",
    "menagerie": f"mvr humanoid h1 menagerie v0, mujoco {mujoco.__version__}",
}
"""Env version per H1 model (``humanoid.h1_model``): runs of the two never share a report cell."""
ENV_VERSION = ENV_VERSIONS[DEFAULT_H1_MODEL]
ENTRY_POINT = "tasks.humanoid.env:H1Env"


def gym_id(task: str) -> str:
    """The gymnasium id of a task, e.g. ``mvr/h1-walk-v0``."""
    return f"mvr/h1-{check_task(task).name}-v0"


def make_env(task: str, seed: int, render: bool = False, h1_model: str = DEFAULT_H1_MODEL,
             ankle_mesh: str | None = None) -> gymnasium.Env:
    """A seeded ``H1Env`` of ``task``; ``render=True`` gives it ``render_mode='rgb_array'``; ``h1_model`` and
    ``ankle_mesh`` (an explicit ankle STL path) choose the robot's collision model."""
    from tasks.humanoid.env import make_env as _make

    return _make(task, seed, render, h1_model=h1_model, ankle_mesh=ankle_mesh)


def env_version(h1_model: str = DEFAULT_H1_MODEL) -> str:
    """The env version string of the suite with this H1 model."""
    return ENV_VERSIONS[check_h1_model(h1_model)]


def configure(spec: TaskSpec, options: Any) -> TaskSpec:
    """The task with a run's ``humanoid.h1_model`` / ``humanoid.h1_ankle_mesh`` (TaskSpec ``configure``; ``options``
    a `HumanoidConfig`). The ankle mesh is resolved here, so a missing asset fails at once with
    `core.assets.MissingAssetError`."""
    h1_model = check_h1_model(getattr(options, "h1_model", DEFAULT_H1_MODEL))
    mesh = ankle_mesh_path(h1_model, getattr(options, "h1_ankle_mesh", "") or None)
    return replace(spec, make_env=partial(make_env, spec.name, h1_model=h1_model,
                                          ankle_mesh=None if mesh is None else str(mesh)),
                   env_version=env_version(h1_model), extra={**spec.extra, "h1_model": h1_model})


DESCRIPTION = "Ten HumanoidBench-style Unitree H1 tasks (h1, no hands; Table 1's nine and pole), return metric"


def suite_specs() -> list[TaskSpec]:
    """The suite's TaskSpecs in canonical order; also registers the gymnasium ids."""
    rig = humanoid_rig()
    specs = []
    for info in TASK_TABLE:
        specs.append(TaskSpec(
            suite=NAME, name=info.name, make_env=partial(make_env, info.name), prompt=info.prompt,
            camera_rig=rig, metric="return", episode_steps=EPISODE_STEPS, paper_budget=PAPER_BUDGET,
            obs_dim=info.obs_dim, action_dim=ACTION_DIM, success_bar=info.success_bar, max_return=MAX_RETURN,
            description=info.description, env_version=ENV_VERSION, progress=progress_fn(info.name),
            extra={"gym_id": gym_id(info.name), "humanoidbench_id": f"h1-{info.name}-v0"},
            title=task_title(info.name), domain="humanoid", group=task_group(info.name),
            order=TABLE_ORDER.index(info.name), configure=configure,
        ))
        if gym_id(info.name) not in gymnasium.registry:  # re-import (e.g. importlib.reload) must not re-register
            gymnasium.register(id=gym_id(info.name), entry_point=ENTRY_POINT, kwargs={"task": info.name},
                               max_episode_steps=EPISODE_STEPS)
    return specs


SUITE = Suite(NAME, DESCRIPTION, tuple(suite_specs()), metric="return", baseline_prompt="a humanoid robot",
              config=HumanoidConfig, probe=PROBE_KIT)
"""The suite's registration."""

__all__ = ["ENV_VERSION", "ENV_VERSIONS", "NAME", "SUITE", "TASK_NAMES", "HumanoidConfig", "configure", "env_version",
           "gym_id", "make_env", "suite_specs"]
