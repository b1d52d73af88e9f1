"""What a run's reward method did, counted as it trains, so a VLM method that never acted is said, not silent.

A run whose method never filmed an episode, never fitted, or never changed the reward the agent saw trains
exactly like task-only; `no_op_reason` names that case and its cause at the end of the run (the CLI's last lines,
``summary.json``'s `core.run_format.SUMMARY_NO_OP`, ``harness show``, ``harness report --check``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np


@dataclass
class Activity:
    """Counters of the method's work over the whole run (checkpointed, so a resumed run counts on)."""

    filmed: int = 0
    """Finished episodes the scorer filmed."""
    segments: int = 0
    """Scored segments handed to the method."""
    updates: int = 0
    """Updates that reported (a refit, or a skip with its reason)."""
    changes: int = 0
    """Updates that changed the reward (the buffer was relabeled)."""
    acted_steps: int = 0
    """Vector steps where ``w * r_VLM`` or an episode bonus was non-zero for some env."""
    first_change_step: int = -1
    """The step of the first update that changed the reward (-1: none did)."""
    last_skip: str = ""
    """The last update's skip reason (its ``skipped_*`` metric, in words), if it skipped."""
    known: bool = True
    """False when resumed from a checkpoint written before these counters were kept (no verdict then)."""

    def on_step(self, weighted_r_vlm: np.ndarray | None, bonus: np.ndarray | None) -> None:
        """Count a step whose shaping term reached the agent."""
        if (weighted_r_vlm is not None and np.any(weighted_r_vlm != 0)) or (bonus is not None and np.any(bonus)):
            self.acted_steps += 1

    def on_update(self, step: int, reward_changed: bool, metrics: dict[str, float]) -> None:
        """Count an update report at ``step``; remember why it skipped, when it did."""
        self.updates += 1
        self.changes += int(reward_changed)
        if reward_changed and self.first_change_step < 0:
            self.first_change_step = step
        skips = [k.removeprefix("skipped_").replace("_", " ") for k, v in metrics.items()
                 if k.startswith("skipped_") and v]
        self.last_skip = ", ".join(skips)

    def state_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_state(cls, state: dict[str, Any] | None) -> Activity:
        """The counters a checkpoint holds (unknown ones for a checkpoint written before they were kept)."""
        if state is None:
            return cls(known=False)
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in state.items() if k in names})


def acts_on_reward(method: Any) -> bool:
    """Whether ``method`` has a VLM part that can change what the agent learns from (task-only has none)."""
    sh = method.shape
    return method.filming is not None or bool(sh.per_step and sh.weight) or sh.episode_bonus or sh.sample_time


def no_op_reason(method: Any, activity: Activity, *, steps: int, episodes: int, n_envs: int,
                 episode_steps: int) -> str | None:
    """One line saying why ``method`` never acted in a run of ``steps`` steps, or None when it did (or has no VLM
    part, or its counters are unknown)."""
    if not activity.known or not acts_on_reward(method):
        return None
    name = method.name or type(method).__name__
    trained_on = 0 <= activity.first_change_step < steps  # a change at the last step reaches no gradient step
    if activity.acted_steps or trained_on:
        return None
    if method.filming is not None and activity.filmed == 0:
        if episodes == 0:
            first = n_envs * episode_steps
            return (f"{name} never filmed an episode: no training episode finished in {steps} steps ({n_envs} envs "
                    f"of episodes up to {episode_steps} steps: the first ends near step {first}); train for more "
                    "steps or with fewer envs (env.n_envs)")
        return f"{name} never filmed an episode: {episodes} training episodes finished, it asked to film none"
    if activity.changes:
        why = f"its first change came at the run's last step ({steps}), so the agent never trained on it"
    elif activity.updates == 0:
        why = f"no update was due in {steps} steps"
    elif activity.last_skip:
        why = (f"its {activity.updates} update(s) skipped ({activity.last_skip}: {activity.segments} segments "
               f"from {activity.filmed} filmed episodes)")
    else:
        why = f"its {activity.updates} update(s) left it unchanged"
    return f"{name} never changed the reward: {why}; the run trained as task-only"
