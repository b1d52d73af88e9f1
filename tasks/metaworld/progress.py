"""Ground-truth progress of CW10 states for the synthetic backbone: the oracle that knows each task.

MetaWorld decides success from one distance per task (its ``info["obj_to_target"]``): the object (or
handle, nail, container handle) against the goal, over the coordinates the task's success check uses,
below a success radius. The oracle reads that distance from the observation alone (39-d: hand xyz
``0:3``, gripper ``3``, first object ``4:7``, second object ``11:14``, goal ``36:39``), so it sees only
states, like f(s), and turns it into progress in [0, 1]:

    progress = 0.25 * reach + 0.75 * clip((d0 - d) / (d0 - radius), 0, 1)

with ``reach = 1 - tanh(|hand - object| / 0.3)`` (getting to the object is the first stage of every task),
``d`` the success distance, ``radius`` the success threshold (the goal term is 1 exactly when MetaWorld
counts a success by distance) and ``d0`` the typical distance at reset (measured on seeds 0-2). Per task
(`ORACLES`): which object, which coordinates, radius and d0, and what MetaWorld checks beyond it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

REACH_SCALE = 0.3
"""Distance (m) at which the reach term has fallen to 1 - tanh(1) = 0.24."""
REACH_WEIGHT = 0.25
"""Share of the reach stage in the oracle's progress; the goal distance has the rest."""


@dataclass(frozen=True)
class Oracle:
    """One task's success geometry, as MetaWorld's ``evaluate_state`` measures it."""

    target: tuple[int, int]
    """Observation indices [start, stop) of the thing that must reach the goal."""
    coords: tuple[int, ...]
    """Coordinates of (target - goal) the success distance uses (0 = x, 1 = y, 2 = z)."""
    radius: float
    """Success when the distance is at most this (m)."""
    d0: float
    """Typical distance at reset (m): progress 0 of the goal term."""
    measures: str
    """What the oracle measures, in words (and what MetaWorld's success check adds, if anything)."""
    tool: tuple[int, int] = (4, 7)
    """Observation indices of what the hand must reach first (the reach term)."""


FIRST, SECOND = (4, 7), (11, 14)
XYZ = (0, 1, 2)

ORACLES: dict[str, Oracle] = {
    "hammer": Oracle(SECOND, (1,), 0.01, 0.10, "nail head to its driven-in position along y (success: the nail "
                     "slide joint > 0.09 m, i.e. this distance < 0.01)"),
    "push-wall": Oracle(FIRST, XYZ, 0.07, 0.27, "cylinder to goal (3-D), around the wall"),
    "faucet-close": Oracle(FIRST, XYZ, 0.07, 0.26, "faucet handle to its closed position (3-D)"),
    "push-back": Oracle(FIRST, XYZ, 0.07, 0.27, "block to goal (3-D)"),
    "stick-pull": Oracle(SECOND, XYZ, 0.12, 0.26, "container handle to goal (3-D; success also needs the stick "
                         "inserted in the handle, which the oracle does not check)"),
    "handle-press-side": Oracle(FIRST, (2,), 0.02, 0.096, "handle height above its pressed-down position (z)"),
    "push": Oracle(FIRST, XYZ, 0.05, 0.21, "cylinder to goal (3-D)"),
    "shelf-place": Oracle(FIRST, XYZ, 0.07, 0.43, "cube to its place on the shelf (3-D)"),
    "window-close": Oracle(FIRST, (0,), 0.05, 0.21, "window handle to its closed position along x"),
    "peg-unplug-side": Oracle(FIRST, XYZ, 0.07, 0.11, "peg to its unplugged position (3-D)"),
}
"""The oracle of each CW10 task (its success distance: ``info["obj_to_target"]`` in MetaWorld 3)."""


def success_distance(task: str, obs: np.ndarray) -> np.ndarray:
    """float[...] MetaWorld's success distance of ``task`` from observations float[..., 39]."""
    o = ORACLES[task]
    obs = np.asarray(obs, dtype=np.float64)
    diff = obs[..., o.target[0] : o.target[1]] - obs[..., 36:39]
    return np.linalg.norm(diff[..., list(o.coords)], axis=-1)


def reach_progress(obs: np.ndarray, tool: tuple[int, int] = FIRST) -> np.ndarray:
    """Closeness of the gripper to the object: 1 - tanh(|hand - object| / 0.3)."""
    obs = np.asarray(obs, dtype=np.float64)
    hand_to_tool = np.linalg.norm(obs[..., 0:3] - obs[..., tool[0] : tool[1]], axis=-1)
    return 1.0 - np.tanh(hand_to_tool / REACH_SCALE)


def oracle_progress(task: str, obs: np.ndarray) -> np.ndarray:
    """float[...] in [0, 1]: 0.25 * reach + 0.75 * goal closeness (1 exactly inside the success radius)."""
    o = ORACLES[task]
    goal = np.clip((o.d0 - success_distance(task, obs)) / (o.d0 - o.radius), 0.0, 1.0)
    return REACH_WEIGHT * reach_progress(obs, o.tool) + (1.0 - REACH_WEIGHT) * goal


def task_progress(task: str):  # noqa: ANN201  (a picklable callable; see TaskSpec.progress)
    """The oracle of ``task`` as a one-argument function of observations."""
    from functools import partial

    if task not in ORACLES:
        raise KeyError(f"no oracle for cw10 task {task!r}; valid: {', '.join(ORACLES)}")
    return partial(oracle_progress, task)
