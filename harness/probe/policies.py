"""The behaviours a probe set is made of, whatever the suite: their labels, random actions and constant holds.

A suite brings its own scripted expert or pose hold in its probe kit (`tasks.suite.ProbeKit`: CW10's MetaWorld
experts in ``tasks/metaworld/expert.py``, the humanoid keyframe hold in ``tasks/humanoid/probe.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tasks.suite import Policy


@dataclass(frozen=True)
class Behaviour:
    """One kind of probe episode: how its actions are chosen (a row label of the probe's tables)."""

    kind: str
    """``expert``, ``noisy``, ``stopped``, ``random`` (CW10); ``passive``, ``hold``, ``hold-noisy``, ``random``
    (humanoid)."""
    noise: float = 0.0
    """Standard deviation of Gaussian noise added to every action, in [-1, 1] units (then clipped)."""
    stop: float | None = None
    """``stopped``: the expert acts for this fraction of its own first-success step on the same seed, then holds."""

    @property
    def name(self) -> str:
        """``expert``, ``noisy-0.3``, ``stopped-0.50``: unique within a set's recipe."""
        if self.stop is not None:
            return f"{self.kind}-{self.stop:.2f}"
        return f"{self.kind}-{self.noise:g}" if self.noise else self.kind

    @property
    def title(self) -> str:
        if self.kind == "stopped":
            return f"expert stopped at {self.stop:.0%} of its success time"
        if self.noise:
            return f"{self.kind} + N(0, {self.noise:g}²) action noise"
        return {"expert": "scripted expert", "random": "uniform random actions", "passive": "zero action",
                "hold": "keyframe pose held"}.get(self.kind, self.kind)


def random_policy(action_dim: int, rng: np.random.Generator) -> Policy:
    """Uniform random actions in [-1, 1]."""
    return lambda obs, succeeded: rng.uniform(-1.0, 1.0, action_dim).astype(np.float32)


def hold_policy(action: np.ndarray, rng: np.random.Generator, noise: float = 0.0) -> Policy:
    """A constant action (the keyframe hold, or zero), with optional Gaussian noise."""
    base = np.asarray(action, np.float32)

    def act(obs: np.ndarray, succeeded: bool) -> np.ndarray:
        if not noise:
            return base.copy()
        return np.clip(base + noise * rng.standard_normal(base.shape), -1.0, 1.0).astype(np.float32)

    return act
