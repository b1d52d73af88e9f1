"""Agents built from config (SBX TQC/SAC, or SB3/sb3-contrib) and the shaped replay buffer.

The algorithm owns the training loop (SB3 style); the harness plugs in a callback and
`ShapedReplayBuffer`, which keeps r_task beside the stored reward so the whole buffer can be
relabeled in one vectorised pass when a reward model changes.
"""

from __future__ import annotations

import io
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.buffers import ReplayBuffer

from harness.config import AgentConfig, RunConfig
from harness.registry import Registry

AGENTS: Registry[str] = Registry("agent")
AGENTS.register("tqc", "tqc", "Truncated Quantile Critics (the paper's agent): SBX/JAX, or sb3-contrib")
AGENTS.register("sac", "sac", "Soft Actor-Critic (algorithms ablation): SBX/JAX, or SB3")
AGENTS.register("ppo", "ppo", "PPO (SB3): trained by roboclip/original only, as the RoboCLIP repository ran it")

RELABEL_CHUNK = 1 << 16


BatchReward = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray]
"""``(obs, next_obs, r_task, success) -> reward`` of a sampled batch (float32[B] each; FuRL's sample-time reward)."""


class ShapedReplayBuffer(ReplayBuffer):
    """SB3 replay buffer that stores r_task (from ``info["r_task"]``) beside the shaped reward.

    Also stored per transition: ``bonus`` (``info["r_bonus"]``, a method's end-of-episode reward such as
    RoboCLIP's, kept through relabels) and ``successes`` (``info["success"]``). ``batch_reward``, when
    set, replaces the stored reward of every sampled batch. Observations are stored as float32 (what the
    networks consume anyway), halving memory; sampling uses the buffer's own seeded generator so
    checkpoints capture it.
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
        self.rng = np.random.default_rng(seed)

    def add(self, obs: np.ndarray, next_obs: np.ndarray, action: np.ndarray, reward: np.ndarray,
            done: np.ndarray, infos: list[dict[str, Any]]) -> None:
        pos = self.pos
        super().add(obs, next_obs, action, reward, done, infos)
        self.task_rewards[pos] = [info.get("r_task", r) for info, r in zip(infos, np.asarray(reward), strict=True)]
        self.bonus[pos] = [info.get("r_bonus", 0.0) for info in infos]
        self.successes[pos] = [info.get("success", 0.0) for info in infos]

    def sample(self, batch_size: int, env: Any = None) -> Any:
        return self.sample_with(self.rng, batch_size, env, self.batch_reward)

    def sample_with(self, rng: np.random.Generator, batch_size: int, env: Any = None,
                    batch_reward: BatchReward | None = None) -> Any:
        """A batch drawn with ``rng``, its rewards from ``batch_reward`` (None: the stored rewards)."""
        if not self.optimize_memory_usage:
            upper = self.buffer_size if self.full else self.pos
            inds = rng.integers(0, upper, size=batch_size)
        elif self.full:  # never sample the slot at `pos`: its next observation is being overwritten
            inds = (rng.integers(1, self.buffer_size, size=batch_size) + self.pos) % self.buffer_size
        else:
            inds = rng.integers(0, self.pos, size=batch_size)
        return self._samples_at(inds, env, rng, batch_reward)

    def _get_samples(self, batch_inds: np.ndarray, env: Any = None) -> Any:
        return self._samples_at(batch_inds, env, self.rng, self.batch_reward)

    def _samples_at(self, batch_inds: np.ndarray, env: Any, rng: np.random.Generator,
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

    def view(self, batch_reward: BatchReward | None, seed: int) -> ReplayBufferView:
        """The same transitions sampled with another reward and generator (FuRL's relay agent)."""
        return ReplayBufferView(self, batch_reward, seed)

    @property
    def n_stored(self) -> int:
        """Transitions currently held (all envs)."""
        return (self.buffer_size if self.full else self.pos) * self.n_envs

    def relabel(self, r_vlm: Callable[[np.ndarray], np.ndarray], weight: float, task_scale: float = 1.0) -> int:
        """rewards = task_scale * r_task + weight * r_vlm(obs) + bonus for every stored transition; returns how many."""
        rows = self.buffer_size if self.full else self.pos
        obs = self.observations[:rows].reshape(rows * self.n_envs, -1)
        flat_task = self.task_rewards[:rows].reshape(-1)
        flat_bonus = self.bonus[:rows].reshape(-1)
        out = self.rewards[:rows].reshape(-1)  # a view: writes land in the buffer
        for lo in range(0, len(obs), RELABEL_CHUNK):
            hi = min(lo + RELABEL_CHUNK, len(obs))
            out[lo:hi] = (task_scale * flat_task[lo:hi] + weight * np.asarray(r_vlm(obs[lo:hi]), dtype=np.float32)
                          + flat_bonus[lo:hi])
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

    def __init__(self, base: ShapedReplayBuffer, batch_reward: BatchReward | None, seed: int) -> None:
        self.base, self.batch_reward = base, batch_reward
        self.rng = np.random.default_rng(seed)

    def sample(self, batch_size: int, env: Any = None) -> Any:
        return self.base.sample_with(self.rng, batch_size, env, self.batch_reward)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.base, name)


ActionHook = Callable[[np.ndarray, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]
"""``(last_obs, actions, buffer_actions) -> (actions, buffer_actions)``: replaces an off-policy agent's choice."""


def set_action_hook(agent: Any, hook: ActionHook) -> None:
    """Route an off-policy agent's exploration actions through ``hook`` (FuRL's relay agent acts for some envs).

    SB3's ``collect_rollouts`` asks ``_sample_action`` for every vector-env step; an instance attribute wraps it.
    """
    original = agent._sample_action

    def _sample_action(learning_starts: int, action_noise: Any = None,
                       n_envs: int = 1) -> tuple[np.ndarray, np.ndarray]:
        actions, buffer_actions = original(learning_starts, action_noise, n_envs)
        return hook(np.asarray(agent._last_obs), actions, buffer_actions)

    agent._sample_action = _sample_action


def linear_schedule(start: float, end: float) -> Callable[[float], float]:
    """SB3 schedule of progress_remaining (1 -> 0): start -> end linearly."""

    def schedule(progress_remaining: float) -> float:
        return end + progress_remaining * (start - end)

    return schedule


def _ent_coef(value: str) -> str | float:
    return value if value.startswith("auto") else float(value)


def ppo_settings(cfg: RunConfig) -> dict[str, Any]:
    """PPO's constructor arguments from the ``roboclip`` section (PPO exists for roboclip/original only)."""
    r = cfg.roboclip
    return {"n_steps": r.ppo_n_steps, "batch_size": r.ppo_batch_size or r.ppo_n_steps * cfg.env.n_envs,
            "n_epochs": r.ppo_n_epochs, "ent_coef": r.ppo_ent_coef, "learning_rate": r.ppo_learning_rate,
            "policy_kwargs": {"net_arch": list(r.ppo_net_arch)}}


def agent_kind(cfg: RunConfig) -> str:
    """The algorithm a run trains: ``agent.name``, except RoboCLIP's original variant, which trains PPO."""
    from harness.runs import base_variant  # sweep labels (``original+agent.gamma=0.9``) name the same variant

    return "ppo" if (cfg.method, base_variant(cfg.variant)) == ("roboclip", "original") else cfg.agent.name


def rollout_transitions(cfg: RunConfig) -> int:
    """Transitions (all envs) an agent collects between training phases: runs are whole multiples of it."""
    if agent_kind(cfg) == "ppo":
        return cfg.roboclip.ppo_n_steps * cfg.env.n_envs
    return cfg.agent.train_every


def build_agent(cfg: AgentConfig, env: Any, seed: int, total_steps: int, n_envs: int, verbose: int = 0,
                ppo: dict[str, Any] | None = None) -> Any:
    """An SBX or SB3 TQC/SAC on ``env`` with the paper's hyperparameters and a ShapedReplayBuffer.

    With ``ppo`` (`ppo_settings`, for roboclip/original) it builds SB3's PPO instead, the RoboCLIP repository's
    agent: on-policy, no replay buffer; of the agent section only ``gamma`` applies.
    """
    AGENTS.get(cfg.name)
    if ppo is not None:
        from stable_baselines3 import PPO

        return PPO("MlpPolicy", env, gamma=cfg.gamma, seed=seed, verbose=verbose, device="cpu", **ppo)
    kwargs: dict[str, Any] = dict(
        learning_rate=linear_schedule(cfg.learning_rate_start, cfg.learning_rate_end),
        buffer_size=cfg.buffer_size,
        learning_starts=cfg.learning_starts,
        batch_size=cfg.batch_size,
        tau=cfg.tau,
        gamma=cfg.gamma,
        train_freq=cfg.train_every // n_envs,
        gradient_steps=cfg.gradient_steps,
        use_sde=cfg.use_sde,
        sde_sample_freq=cfg.sde_sample_freq,
        ent_coef=_ent_coef(cfg.ent_coef),
        replay_buffer_class=ShapedReplayBuffer,
        replay_buffer_kwargs={"seed": seed},
        seed=seed,
        verbose=verbose,
    )
    policy_kwargs: dict[str, Any] = {"net_arch": list(cfg.net_arch)}
    if cfg.name == "tqc":
        kwargs["top_quantiles_to_drop_per_net"] = cfg.top_quantiles_to_drop_per_net
        policy_kwargs["n_quantiles"] = cfg.n_quantiles
    if cfg.backend == "sbx":
        import sbx

        algo = sbx.TQC if cfg.name == "tqc" else sbx.SAC
    else:
        if cfg.name == "tqc":
            from sb3_contrib import TQC as algo  # noqa: N811
        else:
            from stable_baselines3 import SAC as algo  # noqa: N811
        kwargs["device"] = "cpu"
    return algo("MlpPolicy", env, policy_kwargs=policy_kwargs, **kwargs)


# --- agent state: network/optimiser parameters and RNG keys, without pickle ------------------------


def _is_sbx(model: Any) -> bool:
    return type(model).__module__.startswith("sbx")


def _sbx_states(model: Any) -> dict[str, Any]:
    from flax.training.train_state import TrainState

    states = {f"policy.{k}": v for k, v in vars(model.policy).items() if isinstance(v, TrainState)}
    if isinstance(getattr(model, "ent_coef_state", None), TrainState):
        states["ent_coef_state"] = model.ent_coef_state
    return states


def save_agent_state(model: Any, path: Path, policy_keys: dict[str, np.ndarray] | None = None) -> None:
    """Parameters, optimiser states and RNG keys of the agent to ``path`` (msgpack or torch state dict).

    ``policy_keys`` (from `policy_key_snapshot`) replaces the policy's current keys in the file.
    """
    path.write_bytes(agent_state_bytes(model, policy_keys))


def load_agent_state(model: Any, path: Path) -> None:
    """Inverse of `save_agent_state` on an agent built with the same config."""
    load_agent_state_bytes(model, path.read_bytes(), str(path))


def agent_state_bytes(model: Any, policy_keys: dict[str, np.ndarray] | None = None) -> bytes:
    """`save_agent_state`'s payload in memory (a second agent's state inside a method's checkpoint)."""
    if _is_sbx(model):
        from flax import serialization

        payload = {name: serialization.to_state_dict(s) for name, s in _sbx_states(model).items()}
        payload["keys"] = {
            "model.key": np.asarray(model.key),
            "policy.key": np.asarray(model.policy.key),
            "policy.noise_key": np.asarray(model.policy.noise_key),
        }
        if policy_keys:
            payload["keys"].update(policy_keys)
        return bytes(serialization.msgpack_serialize(payload))
    import torch

    state = {"policy": model.policy.state_dict()}
    for name in model._get_torch_save_params()[0]:
        obj = model
        for part in name.split("."):
            obj = getattr(obj, part)
        state[name] = obj.state_dict()
    if getattr(model, "log_ent_coef", None) is not None:
        state["log_ent_coef"] = model.log_ent_coef.detach().clone()
    buf = io.BytesIO()
    torch.save(state, buf)
    return buf.getvalue()


def load_agent_state_bytes(model: Any, data: bytes, where: str = "agent state") -> None:
    """Inverse of `agent_state_bytes` on an agent built with the same config."""
    if _is_sbx(model):
        import jax.numpy as jnp
        from flax import serialization

        payload = serialization.msgpack_restore(data)
        for name, current in _sbx_states(model).items():
            if name not in payload:
                raise ValueError(f"agent checkpoint {where} lacks {name!r}; it was written by a different agent")
            restored = serialization.from_state_dict(current, payload[name])
            owner, attr = (model.policy, name.split(".", 1)[1]) if name.startswith("policy.") else (model, name)
            setattr(owner, attr, restored)
        keys = payload["keys"]
        model.key = jnp.asarray(keys["model.key"])
        model.policy.key = jnp.asarray(keys["policy.key"])
        model.policy.noise_key = jnp.asarray(keys["policy.noise_key"])
        return
    import torch

    state = torch.load(io.BytesIO(data), weights_only=True)
    model.policy.load_state_dict(state["policy"])
    for name in model._get_torch_save_params()[0]:
        obj = model
        for part in name.split("."):
            obj = getattr(obj, part)
        obj.load_state_dict(state[name])
    if "log_ent_coef" in state:
        with torch.no_grad():
            model.log_ent_coef.copy_(state["log_ent_coef"])


def policy_key_snapshot(model: Any) -> dict[str, np.ndarray] | None:
    """The policy's RNG keys (SBX), captured at rollout end so a resume replays the next noise draw."""
    if not _is_sbx(model):
        return None
    return {"policy.key": np.asarray(model.policy.key), "policy.noise_key": np.asarray(model.policy.noise_key)}
