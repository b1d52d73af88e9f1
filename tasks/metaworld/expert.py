"""MetaWorld 3's scripted expert of each CW10 task (``metaworld.policies.Sawyer<Task>V3Policy``), as the reward
probe and the oracle ladder play it.

A scripted expert reaches success and then often lets go (handle-press-side lifts off the handle, the peg is
dropped), so this expert holds still from its first success on: zero hand motion, the gripper as its last action
left it. That turns "reached the goal" into "at the goal at the final step", the success the harness reports.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tasks.base import TaskSpec
from tasks.suite import ProbeKit, ProbeRecipe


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


def cw10_expert(task: TaskSpec, rng: np.random.Generator, *, noise: float = 0.0,
                stop_at: int | None = None) -> ExpertPolicy:
    """`ProbeKit.expert` of the cw10 suite: the task's scripted expert."""
    return ExpertPolicy(task.name, rng, noise=noise, stop_at=stop_at)


PROBE_KIT = ProbeKit(recipe=ProbeRecipe(), expert=cw10_expert)
"""The cw10 suite's probe: the expert-led set with the default recipe."""
