"""FuRL's relay RL schedule: which agent acts in each env (the harness builds and drives the relay agent itself).

FuRL (experiments/train_furl.py): per episode a segment length is drawn from {50, 100, 150, 200}; at
in-episode step t the acting agent is ``order[(t // length) % 2]``, and ``order`` (FuRL agent first, then
the relay agent) is reversed at every episode end. The relay agent's actions get Gaussian noise
(expl_noise 0.2) and are clipped; both agents learn from one buffer; relay RL stops for good once the
positive-embedding buffer holds ``relay_threshold`` (2500) entries. Before ``learning_starts`` every
action is random, whoever's turn it is. With several envs, each keeps its own schedule.
"""

from __future__ import annotations

from typing import Any

import numpy as np

FURL, RELAY = 0, 1


class RelaySchedule:
    """Which agent acts in each env: per-env step counter, segment length and starting agent."""

    def __init__(self, n_envs: int, segments: tuple[int, ...], rng: np.random.Generator) -> None:
        self.segments = tuple(int(s) for s in segments)
        self.rng = rng
        self.ep_step = np.zeros(n_envs, np.int64)
        self.first = np.full(n_envs, FURL, np.int64)
        self.length = np.array([self._draw() for _ in range(n_envs)], np.int64)
        self.active = True

    def _draw(self) -> int:
        return int(self.segments[int(self.rng.integers(len(self.segments)))])

    def relay_envs(self) -> np.ndarray:
        """bool[n_envs]: the envs whose current step the relay agent takes (all False once stopped)."""
        if not self.active:
            return np.zeros(len(self.ep_step), bool)
        return (self.first + self.ep_step // self.length) % 2 == RELAY

    def advance(self) -> None:
        """One vector-env step was taken."""
        self.ep_step += 1

    def episode_end(self, rank: int) -> None:
        """Env ``rank`` finished an episode: swap its starting agent, draw a new segment length."""
        self.ep_step[rank] = 0
        self.first[rank] = 1 - self.first[rank]
        self.length[rank] = self._draw()

    def state_dict(self) -> dict[str, Any]:
        return {"ep_step": self.ep_step, "first": self.first, "length": self.length, "active": self.active}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.ep_step = np.asarray(state["ep_step"], np.int64).copy()
        self.first = np.asarray(state["first"], np.int64).copy()
        self.length = np.asarray(state["length"], np.int64).copy()
        self.active = bool(state["active"])
