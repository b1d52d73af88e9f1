"""The task-reward-only baseline (TQC/SAC on r_task): zero shaping, no rendering."""

from __future__ import annotations

from methods.base import RewardMethod, RewardShape, RunView
from tasks.base import TaskSpec


class TaskOnly(RewardMethod):
    """r = r_task: the plain TQC/SAC baseline of the paper's tables."""

    name = "task-only"

    def __init__(self, cfg: RunView, task: TaskSpec) -> None:
        super().__init__(cfg, task)
        self.shape = RewardShape(sparse_task_reward=cfg.variant == "sparse")
