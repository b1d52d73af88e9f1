"""What the reward probe plays on a humanoid task (a weaker set: no policy here solves one): zero action, the reset
keyframe held by the position servos, the hold with noise, uniform random actions (falls)."""

from __future__ import annotations

from typing import Any

import numpy as np

from tasks.base import TaskSpec
from tasks.humanoid.scenes import keyframe_qpos
from tasks.suite import ProbeKit, ProbeRecipe


def keyframe_action(model: Any, keyframe: np.ndarray) -> np.ndarray:
    """The normalised action whose position-servo targets are the keyframe's joint angles (actions in [-1, 1]
    map linearly onto each actuator's ctrlrange)."""
    low, high = model.actuator_ctrlrange[:, 0], model.actuator_ctrlrange[:, 1]
    joints = model.actuator_trnid[:, 0]
    target = np.asarray(keyframe, np.float64)[model.jnt_qposadr[joints]]
    return np.clip((target - (low + high) / 2) / ((high - low) / 2), -1.0, 1.0).astype(np.float32)


def hold_keyframe(task: TaskSpec, model: Any) -> np.ndarray:
    """The action that holds ``task``'s reset keyframe (`ProbeKit.hold`)."""
    return keyframe_action(model, keyframe_qpos(task.name))


PROBE_KIT = ProbeKit(
    recipe=ProbeRecipe(experts=0, stops=(), noises=(0.1, 0.3), noisy_seeds=1, random=2, passive=1, holds=2),
    hold=hold_keyframe,
    note="a weaker set: no policy here solves a humanoid task, so nothing succeeds; the task's own reward and the "
         "oracle progress are the ground truth (AUROC is undefined)",
)
"""The humanoid suite's probe: no scripted expert, so its set is the hold-led one."""
