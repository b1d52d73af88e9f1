"""``H1Env``: the gymnasium environment of one humanoid task (HumanoidBench ``h1-<task>-v0`` semantics).

Actions in [-1, 1]^19 map linearly onto the position servos' ctrl ranges; one step is 10 physics steps
(50 Hz); episodes truncate after 1000 steps. Reset noise and sit_hard's placement come from the env's own
seeded generator (``reset(seed=...)`` reseeds it, ``reset()`` continues its stream).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding

import tasks.humanoid.scenes as scenes
from tasks.humanoid.cameras import humanoid_rig
from tasks.humanoid.catalog import ACTION_DIM, EPISODE_STEPS, FRAME_SKIP, check_task
from tasks.humanoid.rewards import TASK_RULES, Quantities, balance_contact_fault, pole_collision
from tasks.humanoid.robot import COM_VELOCITY_SENSOR, DEFAULT_H1_MODEL

RESET_NOISE = 0.01  # qpos += U(-0.01, 0.01)
# sit_hard: the robot is placed at x ~ U(0.2, 0.4), y ~ U(-0.15, 0.15) m with yaw ~ U(-1.8, 1.8) rad.
SIT_HARD_X, SIT_HARD_Y, SIT_HARD_YAW = (0.2, 0.4), (-0.15, 0.15), (-1.8, 1.8)


class H1Env(gym.Env[np.ndarray, np.ndarray]):
    """One HumanoidBench-style H1 task; observations concat(qpos, qvel), reward in [0, 1] per step."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(self, task: str = "stand", seed: int | None = None, render_mode: str | None = None,
                 render_view: str = "az180", width: int = 224, height: int = 224,
                 episode_steps: int = EPISODE_STEPS, h1_model: str = DEFAULT_H1_MODEL,
                 ankle_mesh: str | None = None) -> None:
        self.task = check_task(task).name
        self.h1_model = h1_model  # "humanoidbench" (HumanoidBench's h1_pos contacts) or "menagerie"
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        views = humanoid_rig().names()
        if render_view not in views:
            raise ValueError(f"render_view {render_view!r} unknown; valid: {', '.join(views)}")
        if episode_steps < 1:
            raise ValueError(f"episode_steps must be positive, got {episode_steps}")
        self._renderer: Any = None
        self.render_mode, self.render_view = render_mode, render_view
        self.width, self.height, self.episode_steps = width, height, episode_steps

        self.model = scenes.build_model(self.task, h1_model, ankle_mesh)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._keyframe = scenes.keyframe_qpos(self.task)
        low, high = m.actuator_ctrlrange[:, 0].copy(), m.actuator_ctrlrange[:, 1].copy()
        self._ctrl_mid, self._ctrl_half = (low + high) / 2, (high - low) / 2

        def site(name: str) -> int:
            return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, name)

        self._head, self._imu = site("head"), site("imu")
        self._left_foot, self._right_foot = site("left_foot"), site("right_foot")
        self._torso = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "torso_link")
        sensor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, COM_VELOCITY_SENSOR)
        self._com_vel = slice(int(m.sensor_adr[sensor]), int(m.sensor_adr[sensor]) + 3)
        self._chair = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, scenes.CHAIR)
        self._balance_geoms: tuple[int, int, int] | None = None
        if self.task.startswith("balance"):
            floor, pivot, board = (mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, g)
                                   for g in (scenes.FLOOR, scenes.PIVOT_GEOM, scenes.BOARD_GEOM))
            self._balance_geoms = (floor, pivot, board)
        self._pole_geoms: tuple[np.ndarray, int] | None = None
        if self.task == "pole":
            poles = np.array([i for i in range(m.ngeom) if scenes.is_pole(m.geom(i).name)], dtype=np.int64)
            self._pole_geoms = (poles, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, scenes.FLOOR))
        self._reward_fn, self._terminated_fn = TASK_RULES[self.task]

        self.action_space = spaces.Box(-1.0, 1.0, (ACTION_DIM,), np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, (m.nq + m.nv,), np.float64)
        if m.nu != ACTION_DIM:
            raise RuntimeError(f"H1 model has {m.nu} actuators, expected {ACTION_DIM}")
        if seed is not None:
            self._np_random, self._np_random_seed = seeding.np_random(seed)
            self.action_space.seed(seed)
        self._steps = 0
        self._set_keyframe()  # a valid state before the first reset; draws nothing from the generator

    # --- gymnasium API ----------------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self._reset_physics()
        return self._obs(), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (ACTION_DIM,):
            raise ValueError(f"action must have shape ({ACTION_DIM},), got {a.shape}")
        if not np.isfinite(a).all():
            raise ValueError(f"action has non-finite entries: {a}")
        m, d = self.model, self.data
        d.ctrl[:] = self._ctrl_mid + self._ctrl_half * a  # MuJoCo clamps to ctrlrange
        mujoco.mj_step(m, d, nstep=FRAME_SKIP)
        mujoco.mj_rnePostConstraint(m, d)
        q = self.quantities()
        info: dict[str, Any] = self._reward_fn(q)
        terminated = self._terminated_fn(q)
        self._steps += 1
        truncated = self._steps >= self.episode_steps
        return self._obs(), float(info["reward"]), terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """The ``render_view`` of the current state as uint8[H, W, 3] (``render_mode='rgb_array'``), else None."""
        if self.render_mode is None:
            return None
        if self._renderer is None:
            from core.rendering import SceneRenderer

            self._renderer = SceneRenderer(self.model, humanoid_rig(), width=self.width, height=self.height)
        # Positions of the current qpos (mj_step leaves those of its last substep's start), so a frame equals
        # the harness's re-render of capture_state; the next mj_step recomputes all of this anyway.
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)
        return self._renderer.render(self.render_view, data=self.data)

    def close(self) -> None:
        if getattr(self, "_renderer", None) is not None:
            self._renderer.close()
            self._renderer = None

    def __del__(self) -> None:
        self.close()

    # --- internals ----------------------------------------------------------------------------------------

    def _reset_physics(self) -> None:
        """Keyframe, then U(-0.01, 0.01) qpos noise, qvel 0, then sit_hard's robot placement (spec "Reset")."""
        m, d, rng = self.model, self.data, self.np_random
        self._set_keyframe()
        d.qpos[:] += rng.uniform(-RESET_NOISE, RESET_NOISE, m.nq)
        d.qvel[:] = 0.0
        if self.task == "sit_hard":
            d.qpos[0] = rng.uniform(*SIT_HARD_X)
            d.qpos[1] = rng.uniform(*SIT_HARD_Y)
            yaw = rng.uniform(*SIT_HARD_YAW)
            d.qpos[3:7] = (np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2))
        mujoco.mj_normalizeQuat(m, d.qpos)
        mujoco.mj_forward(m, d)
        self._steps = 0

    def _set_keyframe(self) -> None:
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = self._keyframe
        mujoco.mj_forward(self.model, self.data)

    def _obs(self) -> np.ndarray:
        return np.concatenate((self.data.qpos, self.data.qvel))

    def quantities(self) -> Quantities:
        """The reward's named quantities from the current MjData (as left by the last step)."""
        d = self.data
        fault = False
        if self._balance_geoms is not None:
            fault = balance_contact_fault(d.contact.geom, *self._balance_geoms)
        touching = pole_collision(d.contact.geom, *self._pole_geoms) if self._pole_geoms is not None else False
        chair_xy = (float(d.xpos[self._chair, 0]), float(d.xpos[self._chair, 1])) if self._chair >= 0 else (0.0, 0.0)
        return Quantities(
            head_height=float(d.site_xpos[self._head, 2]),
            torso_upright=float(d.xmat[self._torso, 8]),
            left_foot_height=float(d.site_xpos[self._left_foot, 2]),
            right_foot_height=float(d.site_xpos[self._right_foot, 2]),
            imu_height=float(d.site_xpos[self._imu, 2]),
            pelvis_pos=d.qpos[0:3].copy(),
            com_velocity=d.sensordata[self._com_vel].copy(),
            actuator_forces=d.actuator_force.copy(),
            chair_xy=chair_xy,
            balance_contact_fault=fault,
            pole_collision=touching,
        )


def make_env(task: str, seed: int, render: bool = False, h1_model: str = DEFAULT_H1_MODEL,
             ankle_mesh: str | None = None) -> H1Env:
    """A seeded env of ``task`` (the TaskSpec ``make_env``); ``render=True`` enables ``rgb_array`` frames;
    ``h1_model``/``ankle_mesh`` choose the robot's collision model (`tasks.humanoid.robot.h1_spec`)."""
    return H1Env(task, seed=seed, render_mode="rgb_array" if render else None, h1_model=h1_model,
                 ankle_mesh=ankle_mesh)
