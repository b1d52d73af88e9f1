"""The behaviours a probe set is made of: scripted experts, their graded corruptions, and random policies.

CW10: MetaWorld 3's scripted expert of each task (``metaworld.policies.Sawyer<Task>V3Policy``). A scripted expert
reaches success and then often lets go (handle-press-side lifts off the handle, the peg is dropped), so the
probe's expert holds still from its first success on: zero hand motion, the gripper as its last action left it.
That turns "reached the goal" into "at the goal at the final step", the success the harness reports.
Humanoid (a weaker set, no trained policy): passive (zero action: every servo to the middle of its range), the
keyframe pose held by the position servos, the hold with noise, and uniform random actions (falls).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

Policy = Callable[[np.ndarray, bool], np.ndarray]
"""``policy(obs, succeeded) -> action`` in [-1, 1]; ``succeeded``: the last step's success flag."""


@dataclass(frozen=True)
class Behaviour:
    """One kind of probe episode: how its actions are chosen (a row label of the probe's tables)."""

    kind: str
    """``expert``, ``noisy``, ``stopped``, ``random`` (CW10); ``passive``, ``hold``, ``hold-noisy``, ``random``
    (humanoid)."""
    noise: float = 0.0
    """Standard deviation of Gaussian noise added to every action, in [-1, 1] units (then clipped)."""
    stop: float | None = None
    """``stopped``: the expert acts for this fraction of its own first-success step on the same seed, then holds."""

    @property
    def name(self) -> str:
        """``expert``, ``noisy-0.3``, ``stopped-0.50``: unique within a set's recipe."""
        if self.stop is not None:
            return f"{self.kind}-{self.stop:.2f}"
        return f"{self.kind}-{self.noise:g}" if self.noise else self.kind

    @property
    def title(self) -> str:
        if self.kind == "stopped":
            return f"expert stopped at {self.stop:.0%} of its success time"
        if self.noise:
            return f"{self.kind} + N(0, {self.noise:g}²) action noise"
        return {"expert": "scripted expert", "random": "uniform random actions", "passive": "zero action",
                "hold": "keyframe pose held"}.get(self.kind, self.kind)


def expert_class_name(task: str) -> str:
    """MetaWorld's scripted-policy class of a CW10 task (``window-close`` -> ``SawyerWindowCloseV3Policy``)."""
    return "Sawyer" + "".join(p.capitalize() for p in task.split("-")) + "V3Policy"


def scripted_expert(task: str) -> Any:
    """A fresh MetaWorld scripted expert of CW10 task ``task`` (``get_action(obs) -> action``)."""
    import warnings

    import metaworld.policies as policies

    name = expert_class_name(task)
    cls = getattr(policies, name, None)
    if cls is None:
        raise KeyError(f"metaworld.policies has no {name} (task {task!r}); this metaworld version's experts: "
                       f"{', '.join(n for n in dir(policies) if n.endswith('V3Policy'))}")
    warnings.filterwarnings("ignore", message="Constant.*may be too high", category=UserWarning)
    return cls()


class ExpertPolicy:
    """The scripted expert, holding still from its first success (or from step ``stop_at``) on; with noise."""

    def __init__(self, task: str, rng: np.random.Generator, *, noise: float = 0.0, stop_at: int | None = None) -> None:
        self.expert = scripted_expert(task)
        self.rng, self.noise, self.stop_at = rng, float(noise), stop_at
        self.t = 0
        self.holding = False
        self.grip = 0.0

    def __call__(self, obs: np.ndarray, succeeded: bool) -> np.ndarray:
        if succeeded or (self.stop_at is not None and self.t >= self.stop_at):
            self.holding = True  # once holding, always: a held pose that drifts out of success stays a near miss
        if self.holding:
            action = np.array([0.0, 0.0, 0.0, self.grip])
        else:
            action = np.clip(np.asarray(self.expert.get_action(obs), np.float64), -1.0, 1.0)
            self.grip = float(action[-1])
        if self.noise:
            action = action + self.noise * self.rng.standard_normal(action.shape)
        self.t += 1
        return np.clip(action, -1.0, 1.0).astype(np.float32)


def random_policy(action_dim: int, rng: np.random.Generator) -> Policy:
    """Uniform random actions in [-1, 1]."""
    return lambda obs, succeeded: rng.uniform(-1.0, 1.0, action_dim).astype(np.float32)


def keyframe_action(model: Any, keyframe_qpos: np.ndarray) -> np.ndarray:
    """The normalised action whose position-servo targets are the keyframe's joint angles (actions in [-1, 1]
    map linearly onto each actuator's ctrlrange)."""
    low, high = model.actuator_ctrlrange[:, 0], model.actuator_ctrlrange[:, 1]
    joints = model.actuator_trnid[:, 0]
    target = np.asarray(keyframe_qpos, np.float64)[model.jnt_qposadr[joints]]
    return np.clip((target - (low + high) / 2) / ((high - low) / 2), -1.0, 1.0).astype(np.float32)


def hold_policy(action: np.ndarray, rng: np.random.Generator, noise: float = 0.0) -> Policy:
    """A constant action (the keyframe hold, or zero), with optional Gaussian noise."""
    base = np.asarray(action, np.float32)

    def act(obs: np.ndarray, succeeded: bool) -> np.ndarray:
        if not noise:
            return base.copy()
        return np.clip(base + noise * rng.standard_normal(base.shape), -1.0, 1.0).astype(np.float32)

    return act
