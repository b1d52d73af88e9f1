"""Oracle progress: r = r_task + w * progress(s_t), the task's ground-truth progress of each state.

A diagnostic rung between the task reward and MVR (the oracle ladder, benchmarks/oracle_ladder.py): it gives
the agent the very signal the synthetic oracle backbone scores clips with (`TaskSpec.progress`, CW10's success
geometry, tasks/metaworld/progress.py), at a chosen weight, without any VLM, relevance model f or D_ref. If
learning does not improve with it, no method that only recovers that signal can improve learning either.
"""

from __future__ import annotations

import numpy as np

from core.config import ConfigError
from methods.base import RewardMethod, RewardShape, RunView
from tasks.base import TaskSpec

ORACLE_VARIANTS = ("sparse",)
"""sparse: the env's reward is the success flag, as MVR-Sparse's and TQC-Sparse's."""


class OracleProgress(RewardMethod):
    """w * progress(s) of the state each action was taken from, added to (scaled) r_task; renders nothing."""

    name = "oracle"

    @classmethod
    def declared_shape(cls, cfg: RunView, task: TaskSpec) -> RewardShape:
        """r_task (``sparse``: the success flag) + w * progress(s_t) at every step."""
        return RewardShape(weight=cfg.method_config.weight, per_step=True, sparse_task_reward=cfg.variant == "sparse")

    def __init__(self, cfg: RunView, task: TaskSpec) -> None:
        super().__init__(cfg, task)
        if task.progress is None:
            raise ConfigError(f"method 'oracle' needs a task with a ground-truth progress (the CW10 tasks); "
                              f"{task.key} has none")
        self.progress = task.progress

    def reward(self, states: np.ndarray) -> np.ndarray:
        """progress(s) in [0, 1] of states float32[B, obs_dim]."""
        return np.asarray(self.progress(np.asarray(states, np.float32)), np.float32)
