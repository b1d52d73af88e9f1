"""The agent's section (``agent.*``): `AgentConfig`, the ``agent.name`` choices and each agent's published preset,
all derived from the agent registry (runtime/agent_kinds.py)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

from core.config import MAX_BATCH, MAX_SIZE, ConfigError, at_most, in_range, layer_widths, positive
from core.identity_fields import ALWAYS, since
from runtime.agent_kinds import AGENTS, agent_names, agent_presets
from runtime.config.sections import MAX_STEPS

AGENT_NAMES = agent_names()
"""``agent.name`` choices (``harness list agents`` describes them): the selectable entries of `AGENTS`
(runtime/agent_kinds.py, where each agent's facts live); ``ppo`` only comes from a method's AgentSpec."""


@dataclass(frozen=True)
class AgentConfig:
    """The off-policy agent (paper appendix, Table "Hyperparameters of MVR"; other agents: `AGENT_PRESETS`)."""

    SECTION: ClassVar[str] = "agent"

    # the registry's names when the type is first resolved (core.config)
    name: Literal[agent_names()] = field(default="tqc", metadata=ALWAYS)  # type: ignore[valid-type]
    """Algorithm: TQC (the paper's), SAC, their SimBa-network versions, CrossQ or CrossQ with SimBa networks
    (``harness list agents``); a name other than tqc/sac starts from its published settings (AGENT_PRESETS)."""
    backend: Literal["sbx", "sb3"] = field(default="sbx", metadata=ALWAYS)
    """Implementation: SBX (JAX, the paper's) or SB3/sb3-contrib (PyTorch; tqc and sac only)."""
    learning_rate_start: float = field(default=6e-4, metadata=ALWAYS)
    """Learning rate at the first step; decays linearly to ``learning_rate_end`` (SimBa: 1e-4 constant, Lee et al.
    2024; CrossQ: 1e-3 constant, Bhatt et al. 2024)."""
    learning_rate_end: float = field(default=5e-5, metadata=ALWAYS)
    """Learning rate at the last step of the run (crossq agents: must equal ``learning_rate_start``)."""
    batch_size: int = field(default=256, metadata=ALWAYS)
    """Transitions per gradient step (SimBa and CrossQ use 256 too)."""
    buffer_size: int = field(default=1_000_000, metadata=ALWAYS)
    """Replay buffer capacity in transitions (all envs together)."""
    train_every: int = field(default=16, metadata=ALWAYS)
    """Environment transitions (all envs together) between training phases; a multiple of n_envs."""
    gradient_steps: int = field(default=16, metadata=ALWAYS)
    """Gradient steps per training phase (simba agents: 32, SimBa's 2 updates per transition)."""
    tau: float = field(default=0.01, metadata=ALWAYS)
    """Polyak coefficient of the target networks (simba agents: 0.005, SimBa; crossq agents have none)."""
    gamma: float = field(default=0.99, metadata=ALWAYS)
    """Discount factor."""
    use_sde: bool = field(default=True, metadata=ALWAYS)
    """Generalised state-dependent exploration (gSDE; off for the simba and crossq agents, as in their papers)."""
    sde_sample_freq: int = field(default=4, metadata=ALWAYS)
    """Vector-env steps between gSDE noise resamples (SB3 semantics)."""
    n_quantiles: int = field(default=50, metadata=ALWAYS)
    """TQC quantiles per critic network."""
    top_quantiles_to_drop_per_net: int = field(default=5, metadata=ALWAYS)
    """TQC quantiles dropped per network when forming the target."""
    net_arch: tuple[int, ...] = field(default=(256, 256, 256), metadata=ALWAYS)
    """Hidden layer widths of the actor, and of the critics unless ``critic_net_arch`` is set; simba agents: one
    residual block per entry (SBX's SimbaResidualBlock, inner width 4x; SimBa's actor: 128, one block)."""
    critic_net_arch: tuple[int, ...] = field(default=(), metadata=since(()))
    """Hidden widths of each critic; empty: ``net_arch`` (SimBa: 512,512, two blocks of 512, Lee et al. 2024;
    CrossQ: 2048,2048, Bhatt et al. 2024, where SBX's default is 1024,1024)."""
    learning_starts: int = field(default=10_000, metadata=ALWAYS)
    """Transitions collected with random actions before training starts (SimBa and CrossQ: 5000)."""
    ent_coef: str = field(default="auto", metadata=ALWAYS)
    """Entropy coefficient: ``auto`` (learned from 1), ``auto_<init>`` (learned from init; SimBa: auto_0.01) or a
    float as a string, e.g. ``0.1``."""
    target_entropy_scale: float = field(default=1.0, metadata=since(1.0))
    """Target entropy of the learned coefficient = -scale * action dimension (SAC's heuristic: 1; SimBa: 0.5)."""
    weight_decay: float = field(default=0.0, metadata=since(0.0))
    """Decoupled weight decay (AdamW) of actor and critic optimisers; 0: Adam, the paper's (SimBa: 1e-2)."""
    adam_beta1: float = field(default=0.9, metadata=since(0.9))
    """Adam/AdamW beta1 of actor and critic optimisers (beta2 0.999; CrossQ: 0.5, Bhatt et al. 2024)."""
    policy_delay: int = field(default=1, metadata=since(1))
    """Critic updates per actor update (CrossQ: 3, Bhatt et al. 2024; SBX only)."""
    normalize_obs: bool = field(default=False, metadata=since(False))
    """Normalise the networks' observations by running mean and variance of the stored ones (SimBa's RSNorm; the
    buffer, r_VLM and relabeling keep raw states; SBX only)."""

    def validate(self) -> None:
        positive(self, "batch_size", "buffer_size", "train_every", "gradient_steps", "n_quantiles", "policy_delay")
        at_most(self, MAX_BATCH, "batch_size")
        at_most(self, MAX_SIZE, "buffer_size")
        at_most(self, MAX_STEPS, "train_every", "learning_starts")
        at_most(self, 10_000, "gradient_steps", "policy_delay")
        at_most(self, 1_000, "n_quantiles")
        in_range(self, "tau", 0.0, 1.0, low_open=True)
        in_range(self, "gamma", 0.0, 1.0)
        in_range(self, "learning_rate_start", 0.0, 1.0, low_open=True)
        in_range(self, "learning_rate_end", 0.0, 1.0)
        in_range(self, "target_entropy_scale", 0.0, 10.0, low_open=True)
        in_range(self, "weight_decay", 0.0, 1.0)
        if not 0.0 <= self.adam_beta1 < 1.0:
            raise ConfigError(f"agent.adam_beta1 must be in [0, 1), got {self.adam_beta1}")
        if self.learning_rate_end > self.learning_rate_start:
            raise ConfigError(f"agent.learning_rate_end ({self.learning_rate_end:g}) must be <= "
                              f"agent.learning_rate_start ({self.learning_rate_start:g}): the rate decays from start "
                              "to end")
        kind = AGENTS.get(self.name) if self.name in AGENTS else None
        if kind is not None and kind.constant_lr and self.learning_rate_end != self.learning_rate_start:
            raise ConfigError(f"agent.name={self.name} keeps a constant learning rate (SBX's CrossQ has no schedule): "
                              f"set agent.learning_rate_end={self.learning_rate_start:g} (= agent.learning_rate_start)")
        if self.backend == "sb3":
            if kind is not None and "sb3" not in kind.backends:
                raise ConfigError(f"agent.name={self.name} needs agent.backend=sbx: SB3 and sb3-contrib have no SimBa "
                                  "networks or CrossQ")
            if self.policy_delay != 1:
                raise ConfigError(f"agent.policy_delay={self.policy_delay} needs agent.backend=sbx: SB3's SAC and "
                                  "sb3-contrib's TQC update the actor at every critic update")
            if self.normalize_obs:
                raise ConfigError("agent.normalize_obs=true needs agent.backend=sbx: the harness normalises the "
                                  "observations of SBX agents only")
        if self.buffer_size < self.batch_size:
            raise ConfigError(f"agent.buffer_size ({self.buffer_size}) must be >= agent.batch_size "
                              f"({self.batch_size}): a batch is drawn from the buffer")
        if self.learning_starts < 0:
            raise ConfigError(f"agent.learning_starts must be >= 0, got {self.learning_starts}")
        if self.sde_sample_freq < -1:
            raise ConfigError(f"agent.sde_sample_freq must be >= 1, or 0 or -1 (resample only at rollout starts); "
                              f"got {self.sde_sample_freq}")
        if not 0 <= self.top_quantiles_to_drop_per_net < self.n_quantiles:
            raise ConfigError(
                f"agent.top_quantiles_to_drop_per_net must be in [0, agent.n_quantiles={self.n_quantiles}), "
                f"got {self.top_quantiles_to_drop_per_net}"
            )
        layer_widths(self, "net_arch", "256,256,256")
        if self.critic_net_arch:
            layer_widths(self, "critic_net_arch", "512,512")
        if self.ent_coef != "auto":
            try:
                value = float(self.ent_coef.removeprefix("auto_"))
            except ValueError:
                raise ConfigError(f"agent.ent_coef must be 'auto' or a positive float, got {self.ent_coef!r}") from None
            if not math.isfinite(value) or value <= 0:
                raise ConfigError(f"agent.ent_coef must be a positive finite float, got {self.ent_coef!r}")


AGENT_PRESETS: dict[str, dict[str, Any]] = agent_presets()
"""The published settings an agent starts from (``agent.<field>`` values; tqc and sac: the dataclass defaults, the
MVR paper's): each `AgentKind.preset` of runtime/agent_kinds.py, with its sources there. Applied after the defaults
and before the budget preset, the config file and ``--set``. The harness around the agent (``env.n_envs`` = 8,
16-transition rollouts, evaluation) stays the paper's for every agent."""
