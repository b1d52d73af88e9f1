"""The task-reward-only baseline (TQC/SAC on r_task): zero shaping, no rendering."""

from __future__ import annotations

from methods.base import RewardMethod, RewardShape, RunView
from tasks.base import TaskSpec


class TaskOnly(RewardMethod):
    """r = r_task: the plain TQC/SAC baseline of the paper's tables."""

    name = "task-only"

    @classmethod
    def declared_shape(cls, cfg: RunView, task: TaskSpec) -> RewardShape:
        """r_task alone (``sparse``: the success flag)."""
        return RewardShape(sparse_task_reward=cfg.variant == "sparse")
