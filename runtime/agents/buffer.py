"""The shaped replay buffer: SB3's, storing r_task and the end-of-episode bonus beside the shaped reward, and a view
of it for a second agent.

The callback stages each step's parts; `ShapedReplayBuffer.relabel` recomputes every stored reward in one vectorised
pass when a reward model changes (eq. (8), `runtime.shaping`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.buffers import ReplayBuffer

from methods.base import BatchReward
from runtime.agents.obs_norm import ObsNormalizer

RELABEL_CHUNK = 1 << 16


class ShapedReplayBuffer(ReplayBuffer):
    """SB3 replay buffer that stores r_task and the end-of-episode bonus beside the shaped reward.

    The callback hands the step's parts over with `stage_parts` before SB3 stores the transition; without
    them (task-only) the stored reward is r_task. Also stored per transition: ``successes``
    (``info["success"]``). `relabel` recomputes every stored reward with `runtime.shaping.shaped_reward`
    from the parts. ``batch_reward``, when set, replaces the stored reward of every sampled batch.
    Observations are stored as float32 (what the networks consume anyway), halving memory; sampling uses
    the buffer's own seeded generator so checkpoints capture it. With ``obs_norm`` (SimBa's RSNorm) every stored
    state updates it and sampled batches carry normalised observations; stored states, relabeling and
    ``batch_reward`` stay raw.
    """

    def __init__(self, buffer_size: int, observation_space: spaces.Space, action_space: spaces.Space,
                 device: Any = "cpu", n_envs: int = 1, optimize_memory_usage: bool = False,
                 handle_timeout_termination: bool = True, seed: int = 0) -> None:
        super().__init__(buffer_size, observation_space, action_space, device=device, n_envs=n_envs,
                         optimize_memory_usage=optimize_memory_usage,
                         handle_timeout_termination=handle_timeout_termination)
        self.observations = np.zeros_like(self.observations, dtype=np.float32)
        if not optimize_memory_usage:
            self.next_observations = np.zeros_like(self.next_observations, dtype=np.float32)
        self.task_rewards = np.zeros((self.buffer_size, self.n_envs), dtype=np.float32)
        self.bonus = np.zeros((self.buffer_size, self.n_envs), dtype=np.float32)
        self.successes = np.zeros((self.buffer_size, self.n_envs), dtype=np.float32)
        self.batch_reward: BatchReward | None = None
        self.obs_norm: ObsNormalizer | None = None
        self.rng = np.random.default_rng(seed)
        self._staged: tuple[np.ndarray, np.ndarray | None] | None = None

    def stage_parts(self, task_rewards: np.ndarray, bonus: np.ndarray | None) -> None:
        """The r_task and bonus (None: zeros) of the transitions SB3 stores next, float32[n_envs] each."""
        self._staged = (np.array(task_rewards, np.float32), None if bonus is None else np.array(bonus, np.float32))

    def add(self, obs: np.ndarray, next_obs: np.ndarray, action: np.ndarray, reward: np.ndarray,
            done: np.ndarray, infos: list[dict[str, Any]]) -> None:
        pos = self.pos
        if self.obs_norm is not None:
            self.obs_norm.update(np.asarray(obs, np.float64).reshape(self.n_envs, -1))
        super().add(obs, next_obs, action, reward, done, infos)
        if self._staged is None:
            self.task_rewards[pos] = reward
            self.bonus[pos] = 0.0
        else:
            task, bonus = self._staged
            self.task_rewards[pos] = task
            self.bonus[pos] = 0.0 if bonus is None else bonus
            self._staged = None
        self.successes[pos] = [info.get("success", 0.0) for info in infos]

    def sample(self, batch_size: int, env: Any = None) -> Any:
        return self.sample_with(self.rng, batch_size, env, self.batch_reward, self.obs_norm)

    def sample_with(self, rng: np.random.Generator, batch_size: int, env: Any = None,
                    batch_reward: BatchReward | None = None, obs_norm: ObsNormalizer | None = None) -> Any:
        """A batch drawn with ``rng``, its rewards from ``batch_reward`` (None: the stored rewards), its
        observations normalised by ``obs_norm`` (None: raw)."""
        if not self.optimize_memory_usage:
            upper = self.buffer_size if self.full else self.pos
            inds = rng.integers(0, upper, size=batch_size)
        elif self.full:  # never sample the slot at `pos`: its next observation is being overwritten
            inds = (rng.integers(1, self.buffer_size, size=batch_size) + self.pos) % self.buffer_size
        else:
            inds = rng.integers(0, self.pos, size=batch_size)
        return self._samples_at(inds, env, rng, batch_reward, obs_norm)

    def _get_samples(self, batch_inds: np.ndarray, env: Any = None) -> Any:
        return self._samples_at(batch_inds, env, self.rng, self.batch_reward, self.obs_norm)

    def _samples_at(self, batch_inds: np.ndarray, env: Any, rng: np.random.Generator,
                    batch_reward: BatchReward | None, obs_norm: ObsNormalizer | None = None) -> Any:
        samples = self._raw_samples_at(batch_inds, env, rng, batch_reward)
        if obs_norm is None:
            return samples
        return samples._replace(observations=self.to_torch(obs_norm.normalize(samples.observations.numpy())),
                                next_observations=self.to_torch(obs_norm.normalize(samples.next_observations.numpy())))

    def _raw_samples_at(self, batch_inds: np.ndarray, env: Any, rng: np.random.Generator,
                        batch_reward: BatchReward | None) -> Any:
        # SB3 draws the env column from the global generator; draw it from ours instead.
        seed = int(rng.integers(2**31))
        state = np.random.get_state()
        try:
            np.random.seed(seed)
            samples = super()._get_samples(batch_inds, env=env)
            if batch_reward is None:
                return samples
            np.random.seed(seed)  # SB3's first draw is the env column: replay it to find the transitions
            env_inds = np.random.randint(0, high=self.n_envs, size=(len(batch_inds),))
        finally:
            np.random.set_state(state)
        if self.optimize_memory_usage:
            next_obs = self.observations[(batch_inds + 1) % self.buffer_size, env_inds]
        else:
            next_obs = self.next_observations[batch_inds, env_inds]
        r = batch_reward(self.observations[batch_inds, env_inds], next_obs, self.task_rewards[batch_inds, env_inds],
                         self.successes[batch_inds, env_inds])
        return samples._replace(rewards=self.to_torch(np.asarray(r, np.float32).reshape(-1, 1)))

    def view(self, batch_reward: BatchReward | None, seed: int,
             obs_norm: ObsNormalizer | None = None) -> ReplayBufferView:
        """The same transitions sampled with another reward, generator and normaliser (FuRL's relay agent)."""
        return ReplayBufferView(self, batch_reward, seed, obs_norm)

    @property
    def n_stored(self) -> int:
        """Transitions currently held (all envs)."""
        return (self.buffer_size if self.full else self.pos) * self.n_envs

    def relabel(self, reward: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]) -> int:
        """rewards = reward(obs, r_task, bonus) for every stored transition, in chunks; returns how many.

        ``reward`` is eq. (8) with the method's current r_VLM (`runtime.shaping.Shaping.relabel_reward`).
        """
        rows = self.buffer_size if self.full else self.pos
        obs = self.observations[:rows].reshape(rows * self.n_envs, -1)
        flat_task = self.task_rewards[:rows].reshape(-1)
        flat_bonus = self.bonus[:rows].reshape(-1)
        out = self.rewards[:rows].reshape(-1)  # a view: writes land in the buffer
        for lo in range(0, len(obs), RELABEL_CHUNK):
            hi = min(lo + RELABEL_CHUNK, len(obs))
            out[lo:hi] = reward(obs[lo:hi], flat_task[lo:hi], flat_bonus[lo:hi])
        return rows * self.n_envs

    # --- checkpointing: plain arrays, no pickle ---------------------------------------------------
    def state_arrays(self) -> dict[str, np.ndarray]:
        rows = self.buffer_size if self.full else self.pos
        arrays = {
            "observations": self.observations[:rows], "actions": self.actions[:rows],
            "rewards": self.rewards[:rows], "task_rewards": self.task_rewards[:rows],
            "bonus": self.bonus[:rows], "successes": self.successes[:rows],
            "dones": self.dones[:rows], "timeouts": self.timeouts[:rows],
            "meta": np.array([self.pos, int(self.full), self.buffer_size, self.n_envs], dtype=np.int64),
        }
        if not self.optimize_memory_usage:
            arrays["next_observations"] = self.next_observations[:rows]
        return arrays

    def load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        pos, full, size, n_envs = (int(x) for x in arrays["meta"])
        if (size, n_envs) != (self.buffer_size, self.n_envs):
            raise ValueError(
                f"replay buffer checkpoint has buffer_size={size}, n_envs={n_envs}; "
                f"this run has buffer_size={self.buffer_size}, n_envs={self.n_envs}"
            )
        rows = len(arrays["rewards"])
        names = ["observations", "actions", "rewards", "task_rewards", "dones", "timeouts"]
        if not self.optimize_memory_usage:
            names.append("next_observations")
        for name in names:
            getattr(self, name)[:rows] = arrays[name]
        for name in ("bonus", "successes"):  # absent from checkpoints written before they existed
            getattr(self, name)[:rows] = arrays[name] if name in arrays else 0.0
        self.pos, self.full = pos, bool(full)


class ReplayBufferView:
    """A `ShapedReplayBuffer`'s transitions seen by a second agent: own generator, own sample-time reward.

    Everything but ``sample`` reads through to the shared buffer, so both agents learn from one buffer.
    """

    def __init__(self, base: ShapedReplayBuffer, batch_reward: BatchReward | None, seed: int,
                 obs_norm: ObsNormalizer | None = None) -> None:
        self.base, self.batch_reward, self.obs_norm = base, batch_reward, obs_norm
        self.rng = np.random.default_rng(seed)

    def sample(self, batch_size: int, env: Any = None) -> Any:
        return self.base.sample_with(self.rng, batch_size, env, self.batch_reward, self.obs_norm)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.base, name)
