"""Agents built from config: SBX TQC/SAC/CrossQ with MLP or SimBa networks, SB3/sb3-contrib TQC/SAC, or the PPO a
method's `AgentSpec` asks for.

The algorithm owns the training loop (SB3 style); the harness plugs in a callback and `ShapedReplayBuffer`. Every
off-policy agent is the harness's subclass of the library's algorithm (`runtime.agents.overrides`), its SBX policy
likewise.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from methods.base import AgentSpec
from runtime.agent_kinds import AGENTS, AgentKind
from runtime.agents.buffer import ShapedReplayBuffer
from runtime.agents.obs_norm import ObsNormalizer
from runtime.agents.overrides import HarnessAgent, HarnessPolicy, harness_class
from runtime.config import AgentConfig, RunConfig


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
        ppo = AGENTS.get(spec.kind)
        if spec.kind != "ppo":
            raise ValueError(f"an AgentSpec may ask for ppo only (tqc/sac come from agent.name), got {spec.kind!r}")
        return ppo.algorithm("sb3")("MlpPolicy", env, gamma=cfg.gamma, seed=seed, verbose=verbose, device="cpu",
                                    **spec.options)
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
    if cfg.backend not in kind.backends:
        raise ValueError(f"agent.name={cfg.name} needs agent.backend={' or '.join(kind.backends)}")
    algo: Any = kind.algorithm(cfg.backend)  # an SB3/SBX algorithm class
    if cfg.backend == "sbx":
        policy: Any = harness_class(HarnessPolicy, algo.policy_aliases[kind.policy])
        kwargs["policy_delay"] = cfg.policy_delay
        policy_kwargs.update(_sbx_optimizer(cfg, kind))
    else:
        policy = kind.policy
        kwargs["device"] = "cpu"
        policy_kwargs.update(_torch_optimizer(cfg))
    model = harness_class(HarnessAgent, algo)(policy, env, policy_kwargs=policy_kwargs, **kwargs)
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
    evaluation both call ``policy._predict``, which `HarnessPolicy` overrides); the buffer updates ``norm`` with every
    stored state."""
    model.obs_norm = norm
    buffer = getattr(model, "replay_buffer", None)
    if isinstance(buffer, ShapedReplayBuffer):
        buffer.obs_norm = norm
    if not isinstance(model.policy, HarnessPolicy):
        raise TypeError(f"{type(model.policy).__name__} is not a HarnessPolicy: it cannot normalise observations")
    model.policy.obs_norm = norm
