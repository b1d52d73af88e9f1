"""Ground-truth task progress in [0, 1] from observations alone, for synthetic (oracle) reward backbones.

Observations are concat(qpos, qvel): pelvis position obs[0:3], pelvis quaternion (w, x, y, z) obs[3:7], and
the pelvis world-frame linear velocity at obs[nq:nq + 3]. The torso only yaws relative to the pelvis, so
the pelvis tilt is the torso's. Each score is a product of simple clipped ramps, 1 for a solved pose.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial

import numpy as np

from tasks.humanoid.catalog import check_task

STAND_PELVIS = 0.98  # m, keyframe pelvis height
BALANCE_PELVIS, BALANCE_FALL = 1.38, 0.8  # m, pelvis on the board; termination height
SIT_PELVIS, SIT_TOLERANCE = 0.70, 0.28  # m: the sit band's centre; 0 at the standing height
SIT_REACH = 0.5  # m, pelvis-to-chair horizontal distance where on-chair progress reaches 0
SIT_SIMPLE_CHAIR_XY = (-0.25, 0.0)
SPEEDS = {"walk": 1.0, "run": 5.0, "stair": 1.0, "slide": 1.0, "pole": 1.0}  # m/s (pole: walk's, no pole term)


def upright(obs: np.ndarray) -> np.ndarray:
    """Cosine of the pelvis tilt, clipped to [0, 1]: 1 - 2(qx² + qy²)."""
    qx, qy = obs[..., 4], obs[..., 5]
    return np.clip(1.0 - 2.0 * (qx * qx + qy * qy), 0.0, 1.0)


def stand_progress(obs: np.ndarray) -> np.ndarray:
    """Pelvis height relative to standing (0.98 m) times uprightness."""
    return np.clip(obs[..., 2] / STAND_PELVIS, 0.0, 1.0) * upright(obs)


def locomotion_progress(obs: np.ndarray, *, nq: int, speed: float, terrain: bool) -> np.ndarray:
    """Forward (+x) pelvis speed as a fraction of the target, times standing (flat) or uprightness (terrain)."""
    forward = np.clip(obs[..., nq] / speed, 0.0, 1.0)
    return forward * (upright(obs) if terrain else stand_progress(obs))


def sit_progress(obs: np.ndarray, *, chair_index: int | None) -> np.ndarray:
    """Pelvis at seat height (0.70 m), horizontally over the chair, upright."""
    chair_x, chair_y = ((obs[..., chair_index], obs[..., chair_index + 1]) if chair_index is not None
                        else SIT_SIMPLE_CHAIR_XY)
    height = np.clip(1.0 - np.abs(obs[..., 2] - SIT_PELVIS) / SIT_TOLERANCE, 0.0, 1.0)
    reach = np.hypot(obs[..., 0] - chair_x, obs[..., 1] - chair_y)
    return height * np.clip(1.0 - reach / SIT_REACH, 0.0, 1.0) * upright(obs)


def balance_progress(obs: np.ndarray) -> np.ndarray:
    """Pelvis height between the fall height (0.8 m) and standing on the board (1.38 m), times uprightness."""
    return np.clip((obs[..., 2] - BALANCE_FALL) / (BALANCE_PELVIS - BALANCE_FALL), 0.0, 1.0) * upright(obs)


def progress_fn(task: str) -> Callable[[np.ndarray], np.ndarray]:
    """The progress function of a task (picklable: module functions and partials only)."""
    check_task(task)
    nq = 26  # robot qpos; free objects follow it
    if task == "stand":
        return stand_progress
    if task in SPEEDS:
        return partial(locomotion_progress, nq=nq, speed=SPEEDS[task], terrain=task in ("stair", "slide"))
    if task == "sit_simple":
        return partial(sit_progress, chair_index=None)
    if task == "sit_hard":
        return partial(sit_progress, chair_index=nq)  # chair free-joint position follows the robot's qpos
    return balance_progress
