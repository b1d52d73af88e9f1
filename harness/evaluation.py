"""The evaluation protocol: K deterministic episodes on a separate env, the same episodes every time.

Success is ``info["success"]`` at the final step of an episode (MetaWorld; the paper's metric);
the return is the sum of task rewards. The eval env is restored to its initial snapshot before
each evaluation, so every evaluation of a run sees the same goals and resets.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from harness.envs import TrackedEnv

if TYPE_CHECKING:
    from harness.observations import VisualEnv


def evaluate(agent: Any, env: TrackedEnv | VisualEnv, episodes: int, initial: dict[str, Any],
             deterministic: bool = True, method: Any = None, state_dim: int | None = None) -> dict[str, float]:
    """Run ``episodes`` episodes from the snapshot ``initial``; return the eval.csv row (without step).

    ``state_dim``: the state part of an observation the method's r_VLM reads (visual observations); None: all.
    """
    env.restore(initial)
    returns, successes, lengths, r_vlm = [], [], [], []
    for _ in range(episodes):
        obs, _ = env.reset()
        done, total, steps, info = False, 0.0, 0, {}
        states = []
        while not done:
            action, _ = agent.predict(np.asarray(obs)[None], deterministic=deterministic)
            states.append(np.asarray(obs, dtype=np.float32)[:state_dim])
            obs, reward, terminated, truncated, info = env.step(action[0])
            total += float(reward)
            steps += 1
            done = terminated or truncated
        returns.append(total)
        successes.append(float(info.get("success", 0.0)))
        lengths.append(steps)
        if method is not None and method.shapes_reward:
            r_vlm.append(float(np.mean(method.reward(np.stack(states)))))
    row = {
        "return_mean": float(np.mean(returns)),
        "return_std": float(np.std(returns)),
        "success_rate": float(np.mean(successes)),
        "episodes": float(episodes),
        "length_mean": float(np.mean(lengths)),
    }
    if r_vlm:
        row["r_vlm_mean"] = float(np.mean(r_vlm))
    return row
