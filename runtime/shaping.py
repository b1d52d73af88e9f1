"""The shaped reward the agent learns from: the paper's eq. (8), one function used online and by relabels.

    r^MVR(s) = r_task(s) + w * r^VLM(s)                      (eq. 8, unlabelled, between eq:policy_obj and eq:r_vlm)

with r^VLM the method's reward of the state the action was taken from (MVR: eq. (9), ``eq:r_vlm``;
VLM-RM: its state model of eq:r_vlm_rm). Two generalisations the comparison methods need: a scale on
r_task (0 for the VLM-only ablations) and a per-transition bonus (RoboCLIP's end-of-episode
similarity), which is stored beside r_task so that a relabel keeps it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from methods.base import BatchReward


def shaped_reward(r_task: np.ndarray, r_vlm: np.ndarray | float, weight: float, task_scale: float = 1.0,
                  bonus: np.ndarray | None = None) -> np.ndarray:
    """Eq. (8): ``task_scale * r_task + weight * r_vlm (+ bonus)``, float32[B]."""
    out = task_scale * np.asarray(r_task, np.float32) + weight * np.asarray(r_vlm, np.float32)
    if bonus is not None:
        out = out + np.asarray(bonus, np.float32)
    return np.asarray(out, np.float32)


class Shaping:
    """Eq. (8) with the method's declared `RewardShape` and its r^VLM: the online rewards and the relabel rewards.

    ``state_dim``: the width of the state part of an observation when observations carry more (a visual
    embedding appended, `runtime.observations`); every batch the method scores is cut to it, so reward models
    see states only. None: observations are states.
    """

    def __init__(self, method: Any, state_dim: int | None = None) -> None:
        self.method, self.state_dim = method, state_dim

    def states(self, obs: np.ndarray) -> np.ndarray:
        """The state part of observations [..., width] (a view; the observations themselves when they are states)."""
        return obs if self.state_dim is None else obs[..., : self.state_dim]

    def batch_reward(self, fn: BatchReward) -> BatchReward:
        """A sample-time batch reward (``(obs, next_obs, r_task, success) -> r``) that sees the state parts only."""
        if self.state_dim is None:
            return fn

        def on_states(obs: np.ndarray, next_obs: np.ndarray, r_task: np.ndarray, success: np.ndarray) -> np.ndarray:
            return fn(self.states(obs), self.states(next_obs), r_task, success)

        return on_states

    @property
    def shape(self) -> Any:
        """The method's declared `RewardShape`."""
        return self.method.shape

    @property
    def uses_r_vlm(self) -> bool:
        """Whether r^VLM(s_t) enters every stored reward (``shape.per_step``)."""
        return bool(self.shape.per_step)

    @property
    def scales_task_reward(self) -> bool:
        """Whether r_task enters the stored reward scaled (so every step is rewritten, with or without r^VLM)."""
        return float(self.shape.task_reward_scale) != 1.0

    def r_vlm(self, obs: np.ndarray) -> np.ndarray:
        """The method's r^VLM of a batch of observations (their state parts), float32[B]."""
        return np.asarray(self.method.reward(self.states(obs)), np.float32)

    def online(self, r_task: np.ndarray, r_vlm: np.ndarray | None, bonus: np.ndarray | None) -> np.ndarray:
        """The rewards of one vector-env step (``r_vlm`` None: the method has no per-step r^VLM)."""
        sh = self.shape
        if r_vlm is None:
            return shaped_reward(r_task, 0.0, 0.0, sh.task_reward_scale, bonus)
        return shaped_reward(r_task, r_vlm, sh.weight, sh.task_reward_scale, bonus)

    def relabel_reward(self, obs: np.ndarray, r_task: np.ndarray, bonus: np.ndarray) -> np.ndarray:
        """The reward of stored transitions under the method's current r^VLM (what a relabel writes)."""
        sh = self.shape
        r_vlm = self.r_vlm(obs) if sh.per_step else 0.0
        return shaped_reward(r_task, r_vlm, sh.weight, sh.task_reward_scale, bonus)

    def per_transition(self, states: np.ndarray, next_states: np.ndarray, r_task: np.ndarray,
                       successes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(r^VLM(s_t), the reward the agent learns from) of an episode's transitions, under the current method.

        The learned reward is the method's sample-time reward where it declares one (FuRL), else eq. (8) as
        stored; end-of-episode bonuses are left out (RoboCLIP's comes from filming the episode during training)."""
        sh = self.shape
        # a method whose r^VLM never reaches the agent (RoboCLIP's end-of-episode bonus, the baseline) has none: 0
        r_vlm = self.r_vlm(states) if sh.per_step or sh.sample_time else np.zeros(len(states), np.float32)
        if sh.sample_time:
            shaped = self.method.batch_reward(states, next_states, np.asarray(r_task, np.float32),
                                              np.asarray(successes, np.float32))
            return r_vlm, np.asarray(shaped, np.float32)
        return r_vlm, shaped_reward(r_task, r_vlm if sh.per_step else 0.0, sh.weight, sh.task_reward_scale)
