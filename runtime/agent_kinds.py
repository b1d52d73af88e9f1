"""The agents a run can train: one `AgentKind` entry per ``agent.name`` (and ``ppo``, a method's `AgentSpec`) holds
everything that agent is: its algorithm, its networks, the classes of each backend, whether its learning rate is
constant, and its published settings with their sources.

No agent library is imported here (the classes are named as ``module:Class`` and imported when built), so
runtime/config/ derives the names, presets and checks of ``agent.*`` from this registry and runtime/agents/ builds
from it. A new agent is one ``AGENTS.register(...)``: ``harness list agents`` prints the registry.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from core.registry import Registry

TQC = {"sbx": "sbx:TQC", "sb3": "sb3_contrib:TQC"}
SAC = {"sbx": "sbx:SAC", "sb3": "stable_baselines3:SAC"}
CROSSQ = {"sbx": "sbx:CrossQ"}
PPO = {"sb3": "stable_baselines3:PPO"}


@dataclass(frozen=True)
class AgentKind:
    """What an ``agent.name`` builds."""

    algo: str
    """``tqc``, ``sac``, ``crossq`` or ``ppo``: what the builder configures (TQC's quantiles, CrossQ's lack of target
    networks, ...)."""
    policy: str = "MlpPolicy"
    """The policy alias of its networks: ``MlpPolicy`` or ``SimbaPolicy`` (SBX's residual SimBa networks)."""
    backends: Mapping[str, str] = field(default_factory=lambda: dict(TQC))
    """``agent.backend`` -> the algorithm class (``module:Class``); a backend not here is refused (``needs
    agent.backend=...``)."""
    constant_lr: bool = False
    """The algorithm keeps its first learning rate (SBX's CrossQ builds its optimisers without
    ``inject_hyperparams``): ``agent.learning_rate_end`` must equal ``agent.learning_rate_start``."""
    preset: Mapping[str, Any] = field(default_factory=dict)
    """The published settings it starts from (``agent.<field>`` values), applied after the dataclass defaults (the MVR
    paper's) and before the budget preset, the config file and ``--set``; empty: the defaults."""
    sources: str = ""
    """Where ``preset`` comes from (paper, repository, commit)."""
    selectable: bool = True
    """``agent.name`` may name it; False: only a method's `AgentSpec` asks for it (``ppo``)."""

    def algorithm(self, backend: str) -> type:
        """The library's algorithm class on ``backend`` (imported now); KeyError when it has none there."""
        module, _, name = self.backends[backend].partition(":")
        return getattr(importlib.import_module(module), name)


SIMBA: dict[str, Any] = {
    # SimBa (Lee et al. 2024, "SimBa: Simplicity Bias for Scaling Up Parameters in Deep RL"), SAC with SimBa
    # networks as published: SonyResearch/simba configs/agent/sac_simba.yaml, configs/base.yaml and
    # configs/buffer/numpy_uniform.yaml (commit 4e83770b)
    "learning_rate_start": 1e-4, "learning_rate_end": 1e-4,  # actor/critic_learning_rate 1e-4, no schedule
    "weight_decay": 1e-2,                                     # actor/critic_weight_decay (AdamW)
    "net_arch": (128,),                                       # actor_num_blocks 1, actor_hidden_dim 128
    "critic_net_arch": (512, 512),                            # critic_num_blocks 2, critic_hidden_dim 512
    "tau": 0.005,                                             # target_tau
    "ent_coef": "auto_0.01",                                  # temp_initial_value 0.01
    "target_entropy_scale": 0.5,                              # temp_target_entropy_coef -0.5
    "gradient_steps": 32,                                     # updates_per_interaction_step 2 (x 16 transitions)
    "learning_starts": 5_000,                                 # buffer min_length 5000
    "normalize_obs": True,                                    # normalize_observation (RSNorm)
    "use_sde": False,                                         # a Gaussian policy, no gSDE
}
SIMBA_SOURCES = ("Lee et al. 2024 as published: SonyResearch/simba configs/agent/sac_simba.yaml, configs/base.yaml, "
                 "configs/buffer/numpy_uniform.yaml (commit 4e83770b)")
CROSSQ_PRESET: dict[str, Any] = {
    # CrossQ (Bhatt et al., ICLR 2024): the authors' adityab/CrossQ train.py, ``-algo crossq`` (commit 2811ad1e);
    # no target networks and batch renormalisation (momentum 0.99) are SBX CrossQ's own defaults
    "learning_rate_start": 1e-3, "learning_rate_end": 1e-3,  # -lr 1e-3, actor and critic
    "adam_beta1": 0.5,                                        # adam_b1 0.5 (b2 0.999)
    "policy_delay": 3,                                        # policy_delay 3
    "net_arch": (256, 256),                                   # pi [256, 256]
    "critic_net_arch": (2048, 2048),                          # qf [2048, 2048] ("wider critics")
    "learning_starts": 5_000,                                 # -learning_starts 5000
    "use_sde": False,                                         # utd 1 = our 16 gradient steps per 16 transitions
}
CROSSQ_SOURCES = "Bhatt et al., ICLR 2024: the authors' adityab/CrossQ train.py, -algo crossq (commit 2811ad1e)"

AGENTS: Registry[AgentKind] = Registry("agent")
AGENTS.register("tqc", AgentKind("tqc", backends=TQC, sources="the MVR paper's appendix (the dataclass defaults)"),
                "Truncated Quantile Critics (the paper's agent): SBX/JAX, or sb3-contrib")
AGENTS.register("sac", AgentKind("sac", backends=SAC, sources="the MVR paper's appendix (the dataclass defaults)"),
                "Soft Actor-Critic (algorithms ablation): SBX/JAX, or SB3")
AGENTS.register("simba-tqc", AgentKind("tqc", "SimbaPolicy", {"sbx": TQC["sbx"]}, preset=SIMBA,
                                       sources="SimBa's settings on TQC: " + SIMBA_SOURCES),
                "TQC on SimBa residual networks with SimBa's settings (RSNorm, AdamW, UTD 2): SBX")
AGENTS.register("simba-sac", AgentKind("sac", "SimbaPolicy", {"sbx": SAC["sbx"]}, preset=SIMBA,
                                       sources=SIMBA_SOURCES),
                "SimBa as published (Lee et al. 2024): SAC on SimBa networks, RSNorm, AdamW; grid simba: SBX")
AGENTS.register("crossq", AgentKind("crossq", backends=CROSSQ, constant_lr=True, preset=CROSSQ_PRESET,
                                    sources=CROSSQ_SOURCES),
                "CrossQ (Bhatt et al. 2024): SAC without target networks, batch renorm, 2048-wide critics: SBX")
AGENTS.register("simba-crossq", AgentKind(
    "crossq", "SimbaPolicy", CROSSQ, constant_lr=True,
    preset={**CROSSQ_PRESET, "net_arch": (128,), "critic_net_arch": (512, 512), "weight_decay": 1e-2},
    sources="no published configuration: CrossQ's algorithm settings with SimBa's widths, blocks and weight decay"),
                "CrossQ on SimBa residual networks (batch renorm inside the blocks), AdamW: SBX")
AGENTS.register("ppo", AgentKind("ppo", backends=PPO, selectable=False),
                "PPO (SB3): only for a method variant whose registration asks for it (AgentSpec)")


def agent_names() -> tuple[str, ...]:
    """The ``agent.name`` choices, in registration order (``ppo`` only comes from a method's AgentSpec)."""
    return tuple(name for name in AGENTS if AGENTS.get(name).selectable)


def agent_presets() -> dict[str, dict[str, Any]]:
    """``agent.name`` -> its preset, for the agents that have one."""
    return {name: dict(AGENTS.get(name).preset) for name in agent_names() if AGENTS.get(name).preset}
