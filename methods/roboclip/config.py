"""RoboCLIP's config section (``roboclip.*``), a docstring per field."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

from core.config import MAX_BATCH, ConfigError, at_most, in_range, layer_widths, non_negative, positive
from core.identity_fields import ALWAYS
from methods.base import AgentSpec, check_frame_align
from methods.state_fit import StateModelFit

ROBOCLIP_PIXELS = ("auto", "unit", "raw")
ROBOCLIP_VARIANTS = ("adapted", "original")


@dataclass(frozen=True)
class RoboclipConfig(StateModelFit):
    """RoboCLIP (Sontakke et al.): the episode video's similarity to the prompt, added at its last transition."""

    SECTION: ClassVar[str] = "roboclip"

    weight: float = field(default=1.0, metadata=ALWAYS)
    """Multiplier of the end-of-episode similarity (1: unscaled, as RoboCLIP; the MVR paper gives no weight)."""
    task_reward_scale: float = field(default=1.0, metadata=ALWAYS)
    """Multiplier of r_task (1: task reward added, as the MVR paper ran both variants; 0: the repository's)."""
    view: str = field(default="", metadata=ALWAYS)
    """Camera view to film (empty: the task's single view, cam_default for humanoid, corner2 for CW10)."""
    pixels: str = field(default="auto", metadata=ALWAYS)
    """S3D's input range: auto (original on MetaWorld: raw 0-255, as RoboCLIP's metaworld_envs.py; else unit), unit
    ([0, 1], S3D's README and RoboCLIP's kitchen wrapper) or raw (0-255); S3D backbones only."""
    frame_align: str = field(default="start", metadata=ALWAYS)
    """Frames of the episode clip: start of each bin (the repository keeps every 4th frame from 0), middle or center."""
    render_every: int = field(default=1, metadata=ALWAYS)
    """Film one of every this many episodes (1: all, exact rewards); others get the state model's prediction."""
    model_stride: int = field(default=8, metadata=ALWAYS)
    """Every this many states of a filmed episode enter the state model's dataset (render_every > 1 only)."""
    min_episodes: int = field(default=4, metadata=ALWAYS)
    """Filmed episodes the dataset must hold before the first fit."""
    ppo_n_steps: int = field(default=128, metadata=ALWAYS)
    """original (which trains SB3 PPO, not agent.name): PPO steps per env per rollout (the repository's n_steps)."""
    ppo_batch_size: int = field(default=0, metadata=ALWAYS)
    """original: PPO minibatch size (0: n_steps * n_envs, one minibatch per rollout, as the repository)."""
    ppo_n_epochs: int = field(default=1, metadata=ALWAYS)
    """original: PPO epochs per rollout (the repository's)."""
    ppo_ent_coef: float = field(default=0.5, metadata=ALWAYS)
    """original: PPO entropy coefficient (the repository's)."""
    ppo_learning_rate: float = field(default=3e-4, metadata=ALWAYS)
    """original: PPO learning rate (SB3's default, which the repository keeps)."""
    ppo_net_arch: tuple[int, ...] = field(default=(64, 64), metadata=ALWAYS)
    """original: PPO policy and value hidden widths (SB3's default MlpPolicy)."""

    def validate(self) -> None:
        self.validate_fit("min_episodes")
        check_frame_align(self)
        positive(self, "render_every", "model_stride", "ppo_n_steps", "ppo_n_epochs")
        if self.pixels not in ROBOCLIP_PIXELS:
            raise ConfigError(f"roboclip.pixels must be one of {', '.join(ROBOCLIP_PIXELS)}, got {self.pixels!r}")
        if self.ppo_batch_size < 0:
            raise ConfigError(f"roboclip.ppo_batch_size must be >= 0 (0: n_steps * n_envs), got {self.ppo_batch_size}")
        if not self.ppo_net_arch or any(w <= 0 for w in self.ppo_net_arch):
            raise ConfigError(f"roboclip.ppo_net_arch must be positive layer widths, got {self.ppo_net_arch}")
        layer_widths(self, "ppo_net_arch", "64,64")
        non_negative(self, "weight", "task_reward_scale", "ppo_ent_coef")
        in_range(self, "ppo_learning_rate", 0.0, 1.0, low_open=True)
        at_most(self, MAX_BATCH, "ppo_n_steps", "ppo_batch_size")
        at_most(self, 1_000, "ppo_n_epochs")


def roboclip_agent(variant: str | None, section: Any, n_envs: int) -> AgentSpec | None:
    """``original`` trains SB3 PPO with the repository's settings (from the ``roboclip.ppo_*`` keys); else None."""
    if variant != "original":
        return None
    r = section
    options = {"n_steps": r.ppo_n_steps, "batch_size": r.ppo_batch_size or r.ppo_n_steps * n_envs,
               "n_epochs": r.ppo_n_epochs, "ent_coef": r.ppo_ent_coef, "learning_rate": r.ppo_learning_rate,
               "policy_kwargs": {"net_arch": list(r.ppo_net_arch)}}
    return AgentSpec("ppo", options, rollout_transitions=r.ppo_n_steps * n_envs)
