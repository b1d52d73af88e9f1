"""FuRL's config section (``furl.*``), a docstring per field."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar, Literal

from core.config import (
    MAX_BATCH,
    MAX_SIZE,
    MAX_WIDTH,
    ConfigError,
    at_most,
    in_range,
    layer_widths,
    non_negative,
    positive,
)
from core.identity_fields import ALWAYS
from methods.state_fit import StateModelFit


@dataclass(frozen=True)
class FurlConfig(StateModelFit):
    """FuRL (Fu et al.): fuzzy VLM rewards from projection heads aligned online, plus relay RL."""

    SECTION: ClassVar[str] = "furl"

    rho: float = field(default=0.05, metadata=ALWAYS)
    """rho in the critic reward (success - 1) + rho * r_vlm, recomputed for every sampled batch."""
    task_reward: Literal["auto", "sparse", "env"] = field(default="auto", metadata=ALWAYS)
    """sparse: success - 1 (FuRL); env: r_task (the MVR paper's humanoid runs); auto: sparse if the task has success."""
    view: str = field(default="", metadata=ALWAYS)
    """Camera view to film (empty: the task's single view, cam_default for humanoid, corner2 for CW10)."""
    render_every: int = field(default=9, metadata=ALWAYS)
    """Film one of every this many finished episodes (MVR's rendering schedule, as the MVR paper ran FuRL)."""
    frame_stride: int = field(default=8, metadata=ALWAYS)
    """Steps between the filmed frames of an episode (8: MVR's frame budget)."""
    proj_hidden: int = field(default=256, metadata=ALWAYS)
    """Hidden width of the two projection heads (FuRL: 256)."""
    proj_dim: int = field(default=64, metadata=ALWAYS)
    """Output width of the projection heads (FuRL: 64)."""
    proj_lr: float = field(default=1e-4, metadata=ALWAYS)
    """Adam learning rate of the projection heads (FuRL's)."""
    proj_batch_size: int = field(default=256, metadata=ALWAYS)
    """Embeddings per projection-head step."""
    proj_steps: int = field(default=0, metadata=ALWAYS)
    """Projection-head steps per rollout (0: one per agent gradient step, as FuRL's one per env step)."""
    margin: float = field(default=0.1, metadata=ALWAYS)
    """Cosine margin of both alignment losses (FuRL's RewardModel default)."""
    l2_margin: float = field(default=0.25, metadata=ALWAYS)
    """Before the first success: frame pairs whose goal distances differ by more than this are ordered."""
    gap: int = field(default=10, metadata=ALWAYS)
    """Lag in steps between a positive embedding and its lagged positive (FuRL's gap)."""
    embed_buffer_size: int = field(default=20_000, metadata=ALWAYS)
    """Capacity of each of the positive and negative embedding buffers (FuRL's)."""
    relay: bool = field(default=True, metadata=ALWAYS)
    """Relay RL: a task-reward SAC agent acts in alternating segments until relay_threshold positives."""
    relay_threshold: int = field(default=2500, metadata=ALWAYS)
    """Positive embeddings (states of successful episodes up to their success) that end relay RL."""
    relay_segments: tuple[int, ...] = field(default=(50, 100, 150, 200), metadata=ALWAYS)
    """Segment lengths drawn per episode for the alternation of the two agents (FuRL's relay_freqs)."""
    relay_noise: float = field(default=0.2, metadata=ALWAYS)
    """Standard deviation of the Gaussian noise added to the relay agent's actions (FuRL's expl_noise)."""
    relay_lr: float = field(default=1e-4, metadata=ALWAYS)
    """Learning rate of the relay SAC agent (FuRL's)."""
    relay_net_arch: tuple[int, ...] = field(default=(256, 256), metadata=ALWAYS)
    """Hidden widths of the relay SAC agent (FuRL's)."""
    min_frames: int = field(default=16, metadata=ALWAYS)
    """Frames the dataset must hold before the first fit."""

    def validate(self) -> None:
        self.validate_fit("min_frames")
        positive(self, "render_every", "frame_stride", "proj_hidden", "proj_dim", "proj_batch_size", "gap",
                  "embed_buffer_size", "relay_threshold")
        in_range(self, "proj_lr", 0.0, 1.0, low_open=True)
        in_range(self, "relay_lr", 0.0, 1.0, low_open=True)
        if self.proj_steps < 0:
            raise ConfigError(f"furl.proj_steps must be >= 0 (0: one per agent gradient step), got {self.proj_steps}")
        if not self.relay_segments or any(n <= 0 for n in self.relay_segments):
            raise ConfigError(f"furl.relay_segments must be positive step counts, got {self.relay_segments}")
        if not self.relay_net_arch or any(w <= 0 for w in self.relay_net_arch):
            raise ConfigError(f"furl.relay_net_arch must be positive layer widths, got {self.relay_net_arch}")
        layer_widths(self, "relay_net_arch")
        non_negative(self, "rho", "l2_margin", "relay_noise")
        in_range(self, "margin", 0.0, 2.0)
        at_most(self, MAX_WIDTH, "proj_hidden", "proj_dim")
        at_most(self, MAX_BATCH, "proj_batch_size")
        at_most(self, MAX_SIZE, "embed_buffer_size")
