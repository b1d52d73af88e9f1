"""Agents built from config (SBX TQC/SAC/CrossQ with MLP or SimBa networks, or SB3/sb3-contrib) and the shaped
replay buffer.

The algorithm owns the training loop (SB3 style); the harness plugs in a callback and
`ShapedReplayBuffer`, which keeps r_task beside the stored reward so the whole buffer can be
relabeled in one vectorised pass when a reward model changes. `ObsNormalizer` is SimBa's running-statistics
observation normalisation (``agent.normalize_obs``): the buffer keeps raw states, the networks see normalised ones.
"""

from __future__ import annotations

import io
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.running_mean_std import RunningMeanStd

from core.registry import Registry
from methods.base import AgentSpec, BatchReward, RelaySpec
from runtime.config import AgentConfig, RunConfig


@dataclass(frozen=True)
class LibraryInternal:
    """One private attribute or behaviour of SB3/sb3-contrib/SBX that this module relies on.

    The pinned versions (pyproject.toml) are the ones these were checked on; tests/test_sb3_contract.py checks every
    entry against the installed libraries, so an upgrade that renames or changes one fails there, not in results.
    """

    key: str
    """Short stable id (the contract test's parameter id)."""
    owner: str
    """``module:Class`` whose instances carry ``names`` (subclasses included)."""
    names: tuple[str, ...]
    """Attributes an instance must have (methods of the class, or attributes the library sets in ``__init__``)."""
    use: str
    """What this module (or the loop in runtime/training.py) does with them."""
    behaviour: str = ""
    """The behaviour relied on beyond the names existing; empty: the names are all. Each is checked by a test."""


LIBRARY_INTERNALS: tuple[LibraryInternal, ...] = (
    # --- SB3's replay buffer (every backend: SBX reuses SB3's buffers) -------------------------------------
    LibraryInternal(
        "buffer.storage", "stable_baselines3.common.buffers:ReplayBuffer",
        ("observations", "next_observations", "actions", "rewards", "dones", "timeouts", "pos", "full",
         "buffer_size", "n_envs", "optimize_memory_usage", "to_torch"),
        "ShapedReplayBuffer reads and writes the arrays directly (float32 storage, relabel, checkpoints)",
        "the size given is the total over envs: arrays are [size // n_envs, n_envs, ...] and buffer_size is the row "
        "count; add() writes row `pos`, then advances it (wrapping, setting `full`)"),
    LibraryInternal(
        "buffer.get_samples", "stable_baselines3.common.buffers:ReplayBuffer", ("_get_samples",),
        "ShapedReplayBuffer overrides it and calls SB3's to build a batch at given indices",
        "its first global-numpy draw is np.random.randint(0, n_envs, size=len(batch_inds)), the env column: "
        "_raw_samples_at reseeds the global RNG and replays that draw to find the sampled transitions"),
    LibraryInternal(
        "buffer.samples", "stable_baselines3.common.type_aliases:ReplayBufferSamples",
        ("_replace", "observations", "next_observations", "rewards"),
        "batches get their rewards (batch_reward) and observations (RSNorm) swapped with NamedTuple._replace"),
    # --- SB3's off-policy loop (SBX's algorithms inherit it) -------------------------------------------------
    LibraryInternal(
        "loop.sample_action", "stable_baselines3.common.off_policy_algorithm:OffPolicyAlgorithm", ("_sample_action",),
        "RelayAgent replaces _sample_action on the main agent's instance to act for some envs (FuRL)",
        "collect_rollouts calls self._sample_action(learning_starts, action_noise, n_envs) every step and steps the "
        "env with the first of the (actions, buffer_actions) it returns"),
    LibraryInternal(
        "loop.rewards_in_place", "stable_baselines3.common.off_policy_algorithm:OffPolicyAlgorithm",
        ("collect_rollouts",),
        "HarnessCallback (runtime/training.py) shapes callback.locals['rewards'] in place in _on_step",
        "the rewards array in callback.locals after on_step() is the one stored in the replay buffer"),
    LibraryInternal(
        "loop.counters", "stable_baselines3.common.off_policy_algorithm:OffPolicyAlgorithm",
        ("_last_obs", "_last_episode_starts", "_n_updates", "_episode_num", "_stats_window_size",
         "_current_progress_remaining", "ep_info_buffer", "ep_success_buffer", "num_timesteps", "learning_starts"),
        "last_obs/loop_state/set_loop_state checkpoint and restore the loop; RelayAgent copies the progress"),
    # --- SBX (JAX) agents ------------------------------------------------------------------------------------
    LibraryInternal(
        "sbx.predict", "sbx.common.policies:BaseJaxPolicy", ("_predict",),
        "_attach_obs_norm replaces policy._predict on the instance (RSNorm for acting and evaluation)",
        "BaseJaxPolicy.predict calls self._predict(observation, deterministic=...), so an instance attribute wins"),
    LibraryInternal(
        "sbx.train_states", "sbx.common.policies:BaseJaxPolicy", ("actor_state",),
        "_sbx_states finds the policy's flax TrainStates by scanning vars(policy) (plus model.ent_coef_state) "
        "and checkpoints them with flax.serialization",
        "vars(policy) holds every TrainState of the networks (actor_state and the critics' qf*_state) as plain "
        "instance attributes, and setattr of a restored state takes effect"),
    LibraryInternal(
        "sbx.keys", "sbx.common.policies:BaseJaxPolicy", ("key", "noise_key"),
        "agent_state_bytes/policy_key_snapshot save and restore the policy's JAX keys (exploration noise)"),
    LibraryInternal(
        "sbx.model", "sbx.common.off_policy_algorithm:OffPolicyAlgorithmJax", ("key", "ent_coef_state", "train"),
        "the model's JAX key and entropy TrainState are checkpointed; RelayAgent calls train(gradient_steps, "
        "batch_size) on its own agent",
        "train() draws its batch through self.replay_buffer.sample(...), so a buffer override or view is used"),
    # --- SB3 / sb3-contrib (torch) agents --------------------------------------------------------------------
    LibraryInternal(
        "torch.save_params", "stable_baselines3.common.base_class:BaseAlgorithm", ("_get_torch_save_params",),
        "agent_state_bytes saves the state dicts it names (dotted paths from the model) and log_ent_coef",
        "the first list holds dotted attribute paths of objects with state_dict()/load_state_dict()"),
    LibraryInternal(
        "torch.ent_coef.sac", "stable_baselines3.sac.sac:SAC", ("log_ent_coef",),
        "agent_state_bytes saves the learned entropy coefficient (read with getattr: a rename would skip it silently)"),
    LibraryInternal(
        "torch.ent_coef.tqc", "sb3_contrib.tqc.tqc:TQC", ("log_ent_coef",),
        "as torch.ent_coef.sac, for sb3-contrib's TQC"),
)
"""Every private SB3/SBX attribute and behaviour this module (and the loop's callback) relies on, in one place.

Not listed: gymnasium's ``_np_random`` (runtime/envs.py) and SB3's public API (learn, predict, callbacks)."""


@dataclass(frozen=True)
class AgentKind:
    """What an ``agent.name`` builds: the algorithm and the SBX policy alias of its networks."""

    algo: str
    """``tqc``, ``sac``, ``crossq`` or ``ppo``."""
    policy: str = "MlpPolicy"
    """``MlpPolicy`` or ``SimbaPolicy`` (SBX's residual SimBa networks)."""


AGENTS: Registry[AgentKind] = Registry("agent")
AGENTS.register("tqc", AgentKind("tqc"), "Truncated Quantile Critics (the paper's agent): SBX/JAX, or sb3-contrib")
AGENTS.register("sac", AgentKind("sac"), "Soft Actor-Critic (algorithms ablation): SBX/JAX, or SB3")
AGENTS.register("simba-tqc", AgentKind("tqc", "SimbaPolicy"),
                "TQC on SimBa residual networks with SimBa's settings (RSNorm, AdamW, UTD 2): SBX")
AGENTS.register("simba-sac", AgentKind("sac", "SimbaPolicy"),
                "SimBa as published (Lee et al. 2024): SAC on SimBa networks, RSNorm, AdamW; grid simba: SBX")
AGENTS.register("crossq", AgentKind("crossq"),
                "CrossQ (Bhatt et al. 2024): SAC without target networks, batch renorm, 2048-wide critics: SBX")
AGENTS.register("simba-crossq", AgentKind("crossq", "SimbaPolicy"),
                "CrossQ on SimBa residual networks (batch renorm inside the blocks), AdamW: SBX")
AGENTS.register("ppo", AgentKind("ppo"),
                "PPO (SB3): only for a method variant whose registration asks for it (AgentSpec)")

RELABEL_CHUNK = 1 << 16


class ObsNormalizer(RunningMeanStd):
    """SimBa's RSNorm: running mean and variance of every stored observation; ``(x - mean) / sqrt(var + 1e-8)``.

    Updated once per vector-env step with the states the buffer stores (s_t of every env), used for acting,
    evaluation and every sampled batch; float64 statistics, float32 results.
    """

    EPS = 1e-8

    def __init__(self, dim: int) -> None:
        super().__init__(shape=(dim,))

    def normalize(self, obs: Any) -> np.ndarray:
        return ((np.asarray(obs, np.float64) - self.mean) / np.sqrt(self.var + self.EPS)).astype(np.float32)

    def state_arrays(self) -> dict[str, np.ndarray]:
        return {"mean": self.mean.copy(), "var": self.var.copy(), "count": np.asarray(self.count, np.float64)}

    def load_state_arrays(self, arrays: dict[str, Any]) -> None:
        mean = np.asarray(arrays["mean"], np.float64)
        if mean.shape != self.mean.shape:
            raise ValueError(f"observation statistics have shape {mean.shape}, this agent's {self.mean.shape}")
        self.mean, self.var = mean, np.asarray(arrays["var"], np.float64)
        self.count = float(np.asarray(arrays["count"]))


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


def linear_schedule(start: float, end: float) -> Callable[[float], float]:
    """SB3 schedule of progress_remaining (1 -> 0): start -> end linearly."""

    def schedule(progress_remaining: float) -> float:
        return end + progress_remaining * (start - end)

    return schedule


def _ent_coef(value: str) -> str | float:
    return value if value.startswith("auto") else float(value)


def agent_spec(cfg: RunConfig) -> AgentSpec | None:
    """The agent the run's method variant asks for instead of ``agent.name`` (its registration's rule), or None."""
    return cfg.method_info.agent_spec(cfg.variant, cfg.method_config, cfg.env.n_envs)


def agent_kind(cfg: RunConfig) -> str:
    """The algorithm a run trains: ``agent.name``, unless the method's variant asks for another (`agent_spec`)."""
    spec = agent_spec(cfg)
    return cfg.agent.name if spec is None else spec.kind


def rollout_transitions(cfg: RunConfig) -> int:
    """Transitions (all envs) an agent collects between training phases: runs are whole multiples of it."""
    spec = agent_spec(cfg)
    if spec is not None and spec.rollout_transitions:
        return spec.rollout_transitions
    return cfg.agent.train_every


def build_agent(cfg: AgentConfig, env: Any, seed: int, total_steps: int, n_envs: int, verbose: int = 0,
                spec: AgentSpec | None = None, obs_norm: ObsNormalizer | None = None) -> Any:
    """The SBX (or SB3) agent of ``cfg.name`` on ``env`` with the config's hyperparameters and a ShapedReplayBuffer.

    SimBa agents use SBX's ``SimbaPolicy`` of their algorithm; ``agent.normalize_obs`` attaches an `ObsNormalizer`
    (``obs_norm``: share one, a relay agent's). With a ``spec`` asking for ``ppo`` (a method variant's `AgentSpec`)
    it builds SB3's PPO with the spec's options instead: on-policy, no replay buffer; of the agent section only
    ``gamma`` applies.
    """
    kind = AGENTS.get(cfg.name)
    if spec is not None:
        AGENTS.get(spec.kind)
        if spec.kind != "ppo":
            raise ValueError(f"an AgentSpec may ask for ppo only (tqc/sac come from agent.name), got {spec.kind!r}")
        from stable_baselines3 import PPO

        return PPO("MlpPolicy", env, gamma=cfg.gamma, seed=seed, verbose=verbose, device="cpu", **spec.options)
    kwargs: dict[str, Any] = dict(
        learning_rate=linear_schedule(cfg.learning_rate_start, cfg.learning_rate_end),
        buffer_size=cfg.buffer_size,
        learning_starts=cfg.learning_starts,
        batch_size=cfg.batch_size,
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
    if kind.algo != "crossq":  # CrossQ has no target networks
        kwargs["tau"] = cfg.tau
    if cfg.target_entropy_scale != 1.0:
        kwargs["target_entropy"] = -cfg.target_entropy_scale * float(np.prod(env.action_space.shape))
    actor = list(cfg.net_arch)
    net_arch: Any = {"pi": actor, "qf": list(cfg.critic_net_arch)} if cfg.critic_net_arch else actor
    policy_kwargs: dict[str, Any] = {"net_arch": net_arch}
    if kind.algo == "tqc":
        kwargs["top_quantiles_to_drop_per_net"] = cfg.top_quantiles_to_drop_per_net
        policy_kwargs["n_quantiles"] = cfg.n_quantiles
    if cfg.backend == "sbx":
        import sbx

        algo = {"tqc": sbx.TQC, "sac": sbx.SAC, "crossq": sbx.CrossQ}[kind.algo]
        kwargs["policy_delay"] = cfg.policy_delay
        policy_kwargs.update(_sbx_optimizer(cfg, kind))
    else:
        if kind.policy != "MlpPolicy" or kind.algo == "crossq":
            raise ValueError(f"agent.name={cfg.name} needs agent.backend=sbx")
        if kind.algo == "tqc":
            from sb3_contrib import TQC as algo  # noqa: N811
        else:
            from stable_baselines3 import SAC as algo  # noqa: N811
        kwargs["device"] = "cpu"
        policy_kwargs.update(_torch_optimizer(cfg))
    model = algo(kind.policy, env, policy_kwargs=policy_kwargs, **kwargs)
    if cfg.normalize_obs:
        if cfg.backend != "sbx":
            raise ValueError("agent.normalize_obs needs agent.backend=sbx")
        _attach_obs_norm(model, obs_norm or ObsNormalizer(int(np.prod(env.observation_space.shape))))
    return model


def _sbx_optimizer(cfg: AgentConfig, kind: AgentKind) -> dict[str, Any]:
    """SBX policy kwargs of the actor/critic optimiser: none for the paper's Adam (SBX's own default); else
    Adam or AdamW (``weight_decay`` > 0) with ``adam_beta1``, always explicit for SimBa (SBX: AdamW, decay 1e-4) and
    CrossQ (SBX: beta1 0.5) policies, so the config's values are the ones used."""
    plain = kind.policy == "MlpPolicy" and kind.algo != "crossq"
    if plain and cfg.weight_decay == 0.0 and cfg.adam_beta1 == 0.9:
        return {}
    import optax

    opt_kwargs: dict[str, Any] = {"b1": cfg.adam_beta1}
    if cfg.weight_decay > 0.0:
        opt_kwargs["weight_decay"] = cfg.weight_decay
    return {"optimizer_class": optax.adamw if cfg.weight_decay > 0.0 else optax.adam, "optimizer_kwargs": opt_kwargs}


def _torch_optimizer(cfg: AgentConfig) -> dict[str, Any]:
    """SB3 policy kwargs of the optimiser: none for Adam with beta1 0.9, else Adam/AdamW with the config's values."""
    if cfg.weight_decay == 0.0 and cfg.adam_beta1 == 0.9:
        return {}
    import torch

    opt_kwargs: dict[str, Any] = {"betas": (cfg.adam_beta1, 0.999)}
    if cfg.weight_decay > 0.0:
        opt_kwargs["weight_decay"] = cfg.weight_decay
    return {"optimizer_class": torch.optim.AdamW if cfg.weight_decay > 0.0 else torch.optim.Adam,
            "optimizer_kwargs": opt_kwargs}


def _attach_obs_norm(model: Any, norm: ObsNormalizer) -> None:
    """Route the agent's observations through ``norm``: its buffer's samples, and its policy's actions (acting and
    evaluation both call ``policy._predict``); the buffer updates ``norm`` with every stored state."""
    model.obs_norm = norm
    buffer = getattr(model, "replay_buffer", None)
    if isinstance(buffer, ShapedReplayBuffer):
        buffer.obs_norm = norm
    policy = model.policy
    raw_predict = policy._predict

    def _predict(observation: np.ndarray, deterministic: bool = False) -> Any:
        return raw_predict(norm.normalize(observation), deterministic=deterministic)

    policy._predict = _predict


def obs_normalizer(model: Any) -> ObsNormalizer | None:
    """The agent's observation normaliser (``agent.normalize_obs``), or None."""
    return getattr(model, "obs_norm", None)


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


class UnsafeCheckpointError(ValueError):
    """An agent file that torch's weights-only loader refuses: loading it would run code, so it is never loaded."""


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
        norm = obs_normalizer(model)
        if norm is not None:
            payload["obs_norm"] = norm.state_arrays()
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
        norm = obs_normalizer(model)
        if norm is not None:
            if "obs_norm" not in payload:
                raise ValueError(f"agent checkpoint {where} lacks the observation statistics of agent.normalize_obs")
            norm.load_state_arrays(payload["obs_norm"])
        return
    import pickle

    import torch

    try:
        state = torch.load(io.BytesIO(data), weights_only=True)
    except pickle.UnpicklingError:  # torch's text advises weights_only=False: never to be passed on for this file
        raise UnsafeCheckpointError(f"not a safe checkpoint (it would run code to load): {where}") from None
    except (RuntimeError, EOFError) as err:
        first = str(err).strip().split(". ")[0].splitlines()[0][:160] if str(err).strip() else type(err).__name__
        raise ValueError(f"{where} is not a readable torch checkpoint ({first})") from None
    if not isinstance(state, dict) or "policy" not in state:
        raise ValueError(f"{where} holds no agent state (a torch file of something else)")
    try:
        model.policy.load_state_dict(state["policy"])
        for name in model._get_torch_save_params()[0]:
            obj = model
            for part in name.split("."):
                obj = getattr(obj, part)
            obj.load_state_dict(state[name])
    except RuntimeError as err:  # shapes or names that are another agent's
        raise ValueError(f"agent checkpoint {where} does not fit the agent ({str(err).strip()[:160]})") from None
    if "log_ent_coef" in state:
        with torch.no_grad():
            model.log_ent_coef.copy_(state["log_ent_coef"])


def policy_key_snapshot(model: Any) -> dict[str, np.ndarray] | None:
    """The policy's RNG keys (SBX), captured at rollout end so a resume replays the next noise draw."""
    if not _is_sbx(model):
        return None
    return {"policy.key": np.asarray(model.policy.key), "policy.noise_key": np.asarray(model.policy.noise_key)}


# --- the agent's loop state: the only place the runtime reads or writes SB3's private attributes ---------


def last_obs(agent: Any) -> np.ndarray:
    """The observations the agent acts on next (SB3's ``_last_obs``), float32[n_envs, obs_dim]."""
    return np.asarray(agent._last_obs, dtype=np.float32)


def loop_state(agent: Any) -> dict[str, Any]:
    """Counters and episode statistics of the agent's training loop, JSON-ready (for a checkpoint)."""
    return {
        "n_updates": int(agent._n_updates),
        "episode_num": int(agent._episode_num),
        "action_space_rng": agent.action_space.np_random.bit_generator.state,
        "last_episode_starts": np.asarray(agent._last_episode_starts).tolist(),
        "ep_info_buffer": list(agent.ep_info_buffer or []),
        "ep_success_buffer": [float(x) for x in (agent.ep_success_buffer or [])],
    }


def set_loop_state(agent: Any, state: dict[str, Any], step: int, obs: np.ndarray) -> None:
    """Inverse of `loop_state`: the loop continues at ``step`` from observations ``obs`` [n_envs, obs_dim]."""
    from collections import deque

    agent._last_obs = np.asarray(obs).astype(agent.observation_space.dtype)
    agent._last_episode_starts = np.asarray(state["last_episode_starts"], dtype=bool)
    agent.num_timesteps = int(step)
    agent._n_updates = int(state["n_updates"])
    agent._episode_num = int(state["episode_num"])
    agent.action_space.np_random.bit_generator.state = state["action_space_rng"]
    agent.ep_info_buffer = deque(state["ep_info_buffer"], maxlen=agent._stats_window_size)
    agent.ep_success_buffer = deque(state["ep_success_buffer"], maxlen=agent._stats_window_size)


# --- a second agent on the same buffer (a method's `RelaySpec`: FuRL's relay RL) ---------------------------


def relay_config(cfg: AgentConfig, overrides: dict[str, Any]) -> AgentConfig:
    """The relay agent's section: the main agent's, with what the main agent's preset (`AGENT_PRESETS`) set back at
    the defaults (a relay is the spec's plain agent whatever the main one is), then the spec's ``overrides``."""
    from dataclasses import replace

    from runtime.config import AGENT_PRESETS

    plain = AgentConfig()
    reset = {k: getattr(plain, k) for k in AGENT_PRESETS.get(cfg.name, {})}
    return replace(cfg, **{**reset, **overrides})


class RelayAgent:
    """The second agent a `RelaySpec` asks for: acts for the envs ``spec.acting`` names, learns from a view of
    the main agent's buffer with ``spec.batch_reward``, at the main agent's cadence while ``spec.active()``."""

    def __init__(self, main: Any, cfg: AgentConfig, spec: RelaySpec, total_steps: int, n_envs: int) -> None:
        from stable_baselines3.common.logger import Logger

        if not isinstance(getattr(main, "replay_buffer", None), ShapedReplayBuffer):
            raise ValueError("a relay agent needs an off-policy main agent with the harness's replay buffer "
                             f"(agent.name one of {', '.join(n for n in AGENTS.names() if n != 'ppo')})")
        self.main, self.spec = main, spec
        self.gradient_steps, self.batch_size = cfg.gradient_steps, cfg.batch_size
        relay_cfg = relay_config(cfg, spec.agent_overrides)
        if relay_cfg.normalize_obs and obs_normalizer(main) is None:
            raise ValueError("the relay agent normalises observations (agent.normalize_obs) but the main agent does "
                             "not: they would see different states")
        self.agent = build_agent(relay_cfg, main.get_env(), spec.seed, total_steps, n_envs,
                                 obs_norm=obs_normalizer(main))
        self.agent.set_logger(Logger(folder=None, output_formats=[]))
        # one buffer, own reward (and the main agent's statistics when the relay normalises too)
        self.agent.replay_buffer = main.replay_buffer.view(spec.batch_reward, spec.seed, obs_normalizer(self.agent))
        self.noise_rng = np.random.default_rng([spec.seed, 0x52454C])
        self._install_hook()

    def _install_hook(self) -> None:
        """Route the main agent's exploration actions through `_choose` (SB3 asks ``_sample_action`` every step)."""
        main, original = self.main, self.main._sample_action

        def _sample_action(learning_starts: int, action_noise: Any = None,
                           n_envs: int = 1) -> tuple[np.ndarray, np.ndarray]:
            actions, buffer_actions = original(learning_starts, action_noise, n_envs)
            return self._choose(np.asarray(main._last_obs), actions, buffer_actions)

        main._sample_action = _sample_action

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
