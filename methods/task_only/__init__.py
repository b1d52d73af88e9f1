"""The task-reward-only baseline (TQC/SAC on r_task): zero shaping, no rendering."""

from __future__ import annotations

import numpy as np

from methods.base import RewardMethod


class TaskOnly(RewardMethod):
    """r = r_task: the plain TQC/SAC baseline of the paper's tables."""

    name = "task-only"
    weight = 0.0
    shapes_reward = False

    def reward(self, states: np.ndarray) -> np.ndarray:
        return np.zeros(len(states), dtype=np.float32)
