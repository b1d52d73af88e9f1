"""The evaluation protocol: K deterministic episodes on a separate env, the same episodes every time.

Success is ``info["success"]`` at the final step of an episode (MetaWorld; the paper's metric);
the return is the sum of task rewards. The eval env is restored to its initial snapshot before
each evaluation, so every evaluation of a run sees the same goals and resets. `rollouts` is the protocol
itself (``harness analyze`` and ``inspect`` play the same episodes, more of them, with physics states).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from core.stats import spearman
from runtime.envs import TrackedEnv

if TYPE_CHECKING:
    from runtime.observations import VisualEnv

LAST_STEPS = 100
"""The paper's automatic-shaping statistic reads |r_VLM| over the final this many steps of successful episodes."""


@dataclass
class Rollout:
    """One episode of the evaluation protocol."""

    observations: np.ndarray
    """float32[T, obs_dim]: the state each action was taken from (s_0 ... s_{T-1})."""
    final_observation: np.ndarray
    """float32[obs_dim]: s_T, the observation after the last action."""
    task_rewards: np.ndarray
    """float32[T]."""
    successes: np.ndarray
    """float32[T]: info["success"] per step (zeros without a flag)."""
    task_return: float
    """Sum of the task rewards (accumulated in float64, as eval.csv has always been)."""
    physics: np.ndarray | None = None
    """float64[T, state_dim] physics states for re-rendering (when the env records them)."""
    scene: dict[str, np.ndarray] | None = None
    """The episode's scene (`core.rendering.Scene`), recorded with ``physics``."""

    @property
    def length(self) -> int:
        return len(self.task_rewards)

    @property
    def final_success(self) -> float:
        """info["success"] at the final step (the paper's success, MetaWorld)."""
        return float(self.successes[-1]) if len(self.successes) else 0.0

    def succeeded(self, success_bar: float | None = None) -> bool:
        """The final-step flag, or, with ``success_bar`` (return tasks: humanoid), return >= the bar."""
        return self.task_return >= success_bar if success_bar is not None else self.final_success > 0


def success_bar(task: Any) -> float | None:
    """The return that counts as success for a task without a success flag (humanoid), else None (the flag)."""
    return task.success_bar if task.metric == "return" else None


def rollouts(agent: Any, env: TrackedEnv | VisualEnv, episodes: int, initial: dict[str, Any],
             deterministic: bool = True) -> Iterator[Rollout]:
    """The protocol's ``episodes`` episodes from the snapshot ``initial``, one at a time.

    The agent acts on the env's observations (with pixel observations: state + embedding); a `Rollout` holds
    the states the episode record keeps, which is what reward methods read."""
    env.restore(initial)
    for _ in range(episodes):
        obs, _ = env.reset()
        done, total, info = False, 0.0, {}
        while not done:
            action, _ = agent.predict(np.asarray(obs)[None], deterministic=deterministic)
            obs, reward, terminated, truncated, info = env.step(action[0])
            total += float(reward)
            done = terminated or truncated
        record = info["episode_record"]
        states = record["observations"]
        yield Rollout(states, np.asarray(obs, np.float32)[: states.shape[-1]], record["task_rewards"],
                      record["successes"], total, record["physics"], record["scene"])


def evaluate(agent: Any, env: TrackedEnv | VisualEnv, episodes: int, initial: dict[str, Any],
             deterministic: bool = True, method: Any = None, success_bar: float | None = None,
             progress: Callable[[np.ndarray], np.ndarray] | None = None) -> dict[str, float]:
    """Run ``episodes`` episodes from the snapshot ``initial``; return the eval.csv row (without step).

    With the task's ground-truth ``progress``: ``progress_mean`` over the episodes' states, and for each quantity the
    method learns per state (`RewardMethod.state_signals`, MVR's f) its mean ``<symbol>_mean`` and Spearman
    ``corr_<symbol>_progress`` with progress over those states: does the agent climb f without climbing progress?

    With a ``method`` whose r_VLM enters every step (``shape.per_step``):
    ``r_vlm_mean`` (mean r_VLM per episode) and ``r_vlm_abs_last100_success`` (mean
    |r_VLM| over the last `LAST_STEPS` steps of successful episodes; success as `Rollout.succeeded` with
    ``success_bar``), the quantity of the paper's automatic-shaping claim, tracked over training."""
    returns, successes, lengths, r_vlm, tail = [], [], [], [], []
    states: list[np.ndarray] = []
    for ep in rollouts(agent, env, episodes, initial, deterministic):
        states.append(np.asarray(ep.observations, np.float32))
        returns.append(ep.task_return)
        successes.append(ep.final_success)
        lengths.append(ep.length)
        if method is not None and method.shape.per_step:
            r = method.reward(ep.observations)
            r_vlm.append(float(np.mean(r)))
            if ep.succeeded(success_bar):
                tail.append(float(np.mean(np.abs(np.asarray(r[-LAST_STEPS:], np.float64)))))
    row = {
        "return_mean": float(np.mean(returns)),
        "return_std": float(np.std(returns)),
        "success_rate": float(np.mean(successes)),
        "episodes": float(episodes),
        "length_mean": float(np.mean(lengths)),
    }
    if r_vlm:
        row["r_vlm_mean"] = float(np.mean(r_vlm))
    if tail:
        row["r_vlm_abs_last100_success"] = float(np.mean(tail))
    if progress is not None and states:
        row.update(signals_on_states(np.concatenate(states), progress, method))
    return row


def signals_on_states(states: np.ndarray, progress: Callable[[np.ndarray], np.ndarray],
                      method: Any = None) -> dict[str, float]:
    """Ground-truth progress of ``states`` [N, obs_dim] and, per state signal of ``method``, its mean and Spearman
    correlation with progress (eval.csv's ``progress_mean``, ``f_mean``, ``corr_f_progress``)."""
    p = np.asarray(progress(states[None]), np.float64)[0]
    out = {"progress_mean": float(p.mean())}
    for signal in (method.state_signals(states) if method is not None else []):
        v = np.asarray(signal.values, np.float64)
        out[f"{signal.symbol}_mean"] = float(v.mean())
        out[f"corr_{signal.symbol}_progress"] = spearman(v, p)
    return out
