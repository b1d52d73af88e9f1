"""A second agent on the main agent's buffer: the relay agent of a method's `RelaySpec` (FuRL's relay RL)."""

from __future__ import annotations

from typing import Any

import numpy as np

from methods.base import RelaySpec
from runtime.agent_kinds import AGENTS, agent_names
from runtime.agents.buffer import ShapedReplayBuffer
from runtime.agents.build import build_agent
from runtime.agents.obs_norm import obs_normalizer
from runtime.agents.overrides import HarnessAgent
from runtime.agents.state import agent_state_bytes, load_agent_state_bytes
from runtime.config import AgentConfig


def relay_config(cfg: AgentConfig, overrides: dict[str, Any]) -> AgentConfig:
    """The relay agent's section: the main agent's, with what the main agent's preset (`AgentKind.preset`) set back
    at the defaults (a relay is the spec's plain agent whatever the main one is), then the spec's ``overrides``."""
    from dataclasses import replace

    plain = AgentConfig()
    reset = {k: getattr(plain, k) for k in AGENTS.get(cfg.name).preset}
    return replace(cfg, **{**reset, **overrides})


class RelayAgent:
    """The second agent a `RelaySpec` asks for: acts for the envs ``spec.acting`` names, learns from a view of
    the main agent's buffer with ``spec.batch_reward``, at the main agent's cadence while ``spec.active()``."""

    main: Any
    """The main agent: an SB3 or SBX off-policy algorithm with the `HarnessAgent` mixin."""

    def __init__(self, main: Any, cfg: AgentConfig, spec: RelaySpec, total_steps: int, n_envs: int) -> None:
        from stable_baselines3.common.logger import Logger

        if not isinstance(main, HarnessAgent) or not isinstance(getattr(main, "replay_buffer", None),
                                                                 ShapedReplayBuffer):
            raise ValueError("a relay agent needs an off-policy main agent with the harness's replay buffer "
                             f"(agent.name one of {', '.join(agent_names())})")
        self.main, self.spec = main, spec
        self.gradient_steps, self.batch_size = cfg.gradient_steps, cfg.batch_size
        relay_cfg = relay_config(cfg, spec.agent_overrides)
        if relay_cfg.normalize_obs and obs_normalizer(main) is None:
            raise ValueError("the relay agent normalises observations (agent.normalize_obs) but the main agent does "
                             "not: they would see different states")
        self.agent = build_agent(relay_cfg, self.main.get_env(), spec.seed, total_steps, n_envs,
                                 obs_norm=obs_normalizer(main))
        self.agent.set_logger(Logger(folder=None, output_formats=[]))
        # one buffer, own reward (and the main agent's statistics when the relay normalises too)
        self.agent.replay_buffer = self.main.replay_buffer.view(spec.batch_reward, spec.seed,
                                                                obs_normalizer(self.agent))
        self.noise_rng = np.random.default_rng([spec.seed, 0x52454C])
        main.action_hook = self._hook

    def _hook(self, obs: np.ndarray, actions: np.ndarray, buffer_actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The main agent's `HarnessAgent.action_hook`: its exploration actions of every step go through `_choose`."""
        return self._choose(obs, actions, buffer_actions)

    def _choose(self, obs: np.ndarray, actions: np.ndarray,
                buffer_actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        warmup = self.main.num_timesteps < self.main.learning_starts  # random actions for everyone
        mask = self.spec.acting(warmup)
        if mask.any():
            env_a, buf_a = self.act(obs)
            actions, buffer_actions = np.array(actions, copy=True), np.array(buffer_actions, copy=True)
            actions[mask], buffer_actions[mask] = env_a[mask], buf_a[mask]
        return actions, buffer_actions

    def act(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(env actions, buffer actions) of the relay agent for every env: its sample plus Gaussian noise."""
        action, _ = self.agent.predict(obs, deterministic=False)
        scaled = self.agent.policy.scale_action(action)  # to [-1, 1], where FuRL adds its noise
        scaled = np.clip(scaled + self.noise_rng.normal(0.0, self.spec.noise, size=scaled.shape), -1.0, 1.0)
        return self.main.policy.unscale_action(scaled).astype(np.float32), scaled.astype(np.float32)

    def train(self) -> None:
        """The main agent's cadence: its gradient steps on the shared buffer (when the spec is still active)."""
        if not self.spec.active():
            return
        self.agent._current_progress_remaining = self.main._current_progress_remaining
        self.agent.train(gradient_steps=self.gradient_steps, batch_size=self.batch_size)

    @property
    def n_updates(self) -> int:
        return int(self.agent._n_updates)

    def state(self) -> tuple[bytes, dict[str, Any]]:
        """(agent parameters as bytes, JSON-ready counters and generator states) for a checkpoint."""
        return agent_state_bytes(self.agent), {"n_updates": self.n_updates,
                                               "buffer_rng": self.agent.replay_buffer.rng.bit_generator.state,
                                               "noise_rng": self.noise_rng.bit_generator.state}

    def load_state(self, blob: bytes, state: dict[str, Any], where: str = "relay agent") -> None:
        """Inverse of `state`."""
        load_agent_state_bytes(self.agent, blob, where)
        self.agent._n_updates = int(state["n_updates"])
        self.agent.replay_buffer.rng.bit_generator.state = state["buffer_rng"]
        self.noise_rng.bit_generator.state = state["noise_rng"]
