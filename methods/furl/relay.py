"""FuRL's relay RL: a task-reward SAC agent takes over alternating segments of each episode until enough positives.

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


class RelayAgent:
    """The relay SAC agent, acting through the main agent's action hook and trained on the shared buffer."""

    def __init__(self, main: Any, run_cfg: Any, task_reward: Any, seed: int) -> None:
        from dataclasses import replace

        from stable_baselines3.common.logger import Logger

        from harness import agents as agent_lib

        f, a = run_cfg.furl, run_cfg.agent
        n_envs = run_cfg.env.n_envs
        cfg = replace(a, name="sac", use_sde=False, learning_rate_start=f.relay_lr, learning_rate_end=f.relay_lr,
                      net_arch=tuple(f.relay_net_arch), buffer_size=2 * n_envs, learning_starts=0)
        self.main, self.gradient_steps, self.batch_size = main, a.gradient_steps, a.batch_size
        self.agent = agent_lib.build_agent(cfg, main.get_env(), seed, run_cfg.steps or 0, n_envs)
        self.agent.set_logger(Logger(folder=None, output_formats=[]))
        self.agent.replay_buffer = main.replay_buffer.view(task_reward, seed)  # one buffer, the task reward only
        self.noise = float(f.relay_noise)

    def act(self, obs: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """(env actions, buffer actions) of the relay agent for every env: its sample plus Gaussian noise."""
        action, _ = self.agent.predict(obs, deterministic=False)
        scaled = self.agent.policy.scale_action(action)  # to [-1, 1], where FuRL adds its noise
        scaled = np.clip(scaled + rng.normal(0.0, self.noise, size=scaled.shape), -1.0, 1.0)
        return self.main.policy.unscale_action(scaled).astype(np.float32), scaled.astype(np.float32)

    def train(self) -> None:
        """The same cadence as the main agent: its gradient steps on the shared buffer."""
        self.agent._current_progress_remaining = self.main._current_progress_remaining
        self.agent.train(gradient_steps=self.gradient_steps, batch_size=self.batch_size)

    def state_dict(self) -> dict[str, Any]:
        from harness import agents as agent_lib

        blob = agent_lib.agent_state_bytes(self.agent)
        return {"agent": np.frombuffer(blob, np.uint8).copy(), "n_updates": int(self.agent._n_updates),
                "buffer_rng": self.agent.replay_buffer.rng.bit_generator.state}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        from harness import agents as agent_lib

        agent_lib.load_agent_state_bytes(self.agent, np.asarray(state["agent"], np.uint8).tobytes(), "relay agent")
        self.agent._n_updates = int(state["n_updates"])
        self.agent.replay_buffer.rng.bit_generator.state = state["buffer_rng"]
