"""FuRL's config section (``furl.*``), a docstring per field."""

from __future__ import annotations

from dataclasses import dataclass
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
from methods.state_fit import StateModelFit


@dataclass(frozen=True)
class FurlConfig(StateModelFit):
    """FuRL (Fu et al.): fuzzy VLM rewards from projection heads aligned online, plus relay RL."""

    SECTION: ClassVar[str] = "furl"

    rho: float = 0.05
    """rho in the critic reward (success - 1) + rho * r_vlm, recomputed for every sampled batch."""
    task_reward: Literal["auto", "sparse", "env"] = "auto"
    """sparse: success - 1 (FuRL); env: r_task (the MVR paper's humanoid runs); auto: sparse if the task has success."""
    view: str = ""
    """Camera view to film (empty: the task's single view, cam_default for humanoid, corner2 for CW10)."""
    render_every: int = 9
    """Film one of every this many finished episodes (MVR's rendering schedule, as the MVR paper ran FuRL)."""
    frame_stride: int = 8
    """Steps between the filmed frames of an episode (8: MVR's frame budget)."""
    proj_hidden: int = 256
    """Hidden width of the two projection heads (FuRL: 256)."""
    proj_dim: int = 64
    """Output width of the projection heads (FuRL: 64)."""
    proj_lr: float = 1e-4
    """Adam learning rate of the projection heads (FuRL's)."""
    proj_batch_size: int = 256
    """Embeddings per projection-head step."""
    proj_steps: int = 0
    """Projection-head steps per rollout (0: one per agent gradient step, as FuRL's one per env step)."""
    margin: float = 0.1
    """Cosine margin of both alignment losses (FuRL's RewardModel default)."""
    l2_margin: float = 0.25
    """Before the first success: frame pairs whose goal distances differ by more than this are ordered."""
    gap: int = 10
    """Lag in steps between a positive embedding and its lagged positive (FuRL's gap)."""
    embed_buffer_size: int = 20_000
    """Capacity of each of the positive and negative embedding buffers (FuRL's)."""
    relay: bool = True
    """Relay RL: a task-reward SAC agent acts in alternating segments until relay_threshold positives."""
    relay_threshold: int = 2500
    """Positive embeddings (states of successful episodes up to their success) that end relay RL."""
    relay_segments: tuple[int, ...] = (50, 100, 150, 200)
    """Segment lengths drawn per episode for the alternation of the two agents (FuRL's relay_freqs)."""
    relay_noise: float = 0.2
    """Standard deviation of the Gaussian noise added to the relay agent's actions (FuRL's expl_noise)."""
    relay_lr: float = 1e-4
    """Learning rate of the relay SAC agent (FuRL's)."""
    relay_net_arch: tuple[int, ...] = (256, 256)
    """Hidden widths of the relay SAC agent (FuRL's)."""
    min_frames: int = 16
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
