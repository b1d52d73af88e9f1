"""A toy suite in one registration: its own MuJoCo env (a puck sliding to a goal), config section, metric, baseline
prompt, oracle progress and probe expert. Importing this module registers it (``MVR_HARNESS_PLUGINS`` names it so
sweep and probe workers register it too); `tests/tasks/test_toy_suite.py` drives the harness with it."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import partial
from typing import Any, ClassVar

import gymnasium
import mujoco
import numpy as np

import tasks
from core.rendering import CameraRig, azimuth_views
from tasks.base import TaskSpec
from tasks.suite import ProbeKit, ProbeRecipe, Suite

NAME = "toy"
EPISODE_STEPS = 40
GOAL = 1.0
XML = """
<mujoco model="toy-puck">
  <option timestep="0.02"/>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="3 3 0.1" rgba="0.8 0.8 0.8 1"/>
    <body name="puck" pos="0 0 0.05">
      <joint name="x" type="slide" axis="1 0 0" range="-2 2" damping="2"/>
      <geom type="box" size="0.06 0.06 0.05" rgba="0.9 0.2 0.2 1" mass="0.5"/>
    </body>
    <site name="goal" pos="1 0 0.01" size="0.05" rgba="0.2 0.8 0.2 1"/>
  </worldbody>
  <actuator><motor joint="x" gear="4" ctrlrange="-1 1"/></actuator>
</mujoco>
"""


@dataclass(frozen=True)
class ToyConfig:
    """Toy suite options."""

    SECTION: ClassVar[str] = "toy"

    push: float = field(default=1.0)
    """Gain on the action (undeclared identity: enters a run's id only away from 1.0)."""


class PuckEnv(gymnasium.Env):
    """A puck on a rail pushed toward x = 1: obs (x, x'), reward 1 - |x - 1| (>= 0), success within 0.1 of it."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": []}

    def __init__(self, seed: int, push: float = 1.0) -> None:
        self.model = mujoco.MjModel.from_xml_string(XML)
        self.data = mujoco.MjData(self.model)
        self.push, self.t = push, 0
        self.observation_space = gymnasium.spaces.Box(-np.inf, np.inf, (2,), np.float64)
        self.action_space = gymnasium.spaces.Box(-1.0, 1.0, (1,), np.float32)
        self._rng = np.random.default_rng(seed)

    def _obs(self) -> np.ndarray:
        return np.array([self.data.qpos[0], self.data.qvel[0]])

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[0] = self._rng.uniform(-0.2, 0.2)
        mujoco.mj_forward(self.model, self.data)
        self.t = 0
        return self._obs(), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        self.data.ctrl[0] = float(np.clip(np.asarray(action).reshape(-1)[0] * self.push, -1.0, 1.0))
        mujoco.mj_step(self.model, self.data, nstep=5)
        self.t += 1
        x = float(self.data.qpos[0])
        success = float(abs(x - GOAL) < 0.1)
        return self._obs(), 1.0 - min(abs(x - GOAL), 1.0), False, self.t >= EPISODE_STEPS, {"success": success}


def make_env(seed: int, render: bool = False, push: float = 1.0) -> PuckEnv:
    return PuckEnv(seed, push)


def configure(spec: TaskSpec, options: Any) -> TaskSpec:
    """The task as ``toy.push`` builds it."""
    from dataclasses import replace

    push = getattr(options, "push", 1.0)
    return replace(spec, make_env=partial(make_env, push=push), env_version=f"toy puck v1 push {push:g}")


def progress(obs: np.ndarray) -> np.ndarray:
    """Oracle progress of observations [..., 2]: the share of the way from 0 to the goal."""
    return np.clip(np.asarray(obs)[..., 0] / GOAL, 0.0, 1.0)


def expert(task: TaskSpec, rng: np.random.Generator, *, noise: float = 0.0,
           stop_at: int | None = None) -> Any:
    """Push toward the goal, brake near it; hold still after the first success or from ``stop_at``."""
    state = {"t": 0, "hold": False}

    def act(obs: np.ndarray, succeeded: bool) -> np.ndarray:
        state["hold"] = state["hold"] or succeeded or (stop_at is not None and state["t"] >= stop_at)
        a = 0.0 if state["hold"] else float(np.clip(3.0 * (GOAL - obs[0]) - 0.8 * obs[1], -1.0, 1.0))
        state["t"] += 1
        out = np.array([a]) + (noise * rng.standard_normal(1) if noise else 0.0)
        return np.clip(out, -1.0, 1.0).astype(np.float32)

    return act


RIG = CameraRig(views=azimuth_views((0, 90, 180, 270), distance=2.5, elevation=-30.0, lookat=(0.5, 0.0, 0.0)),
                default_views=("az000", "az090", "az180", "az270"))
SPEC = TaskSpec(suite=NAME, name="reach", make_env=make_env, prompt="a red puck slides onto the green goal",
                camera_rig=RIG, metric="success", episode_steps=EPISODE_STEPS, paper_budget=20_000, obs_dim=2,
                action_dim=1, description="toy: push a puck onto a goal", env_version="toy puck v1 push 1",
                progress=progress, configure=configure)
SUITE = Suite(NAME, "a toy suite registered by a test", (SPEC,), metric="success",
              baseline_prompt="a red puck", config=ToyConfig,
              probe=ProbeKit(recipe=ProbeRecipe(experts=2, expert_tries=4, stops=(0.5,), stopped_seeds=1,
                                                noises=(1.0,), noisy_seeds=1, random=2), expert=expert))

if NAME not in tasks.SUITES:
    tasks.register_suite(SUITE)
