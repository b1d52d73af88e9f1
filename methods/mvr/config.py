"""MVR's config section (``mvr.*``): the paper's Table "Hyperparameters of MVR", a docstring per field."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

from core.config import (
    MAX_BATCH,
    MAX_SIZE,
    MAX_WIDTH,
    ConfigError,
    at_most,
    device_name,
    in_range,
    non_negative,
    positive,
    positive_number,
)
from core.identity_fields import ALWAYS, since
from methods.base import check_frame_align


@dataclass(frozen=True)
class MvrConfig:
    """MVR (paper section 4 and appendix Table "Hyperparameters of MVR")."""

    SECTION: ClassVar[str] = "mvr"

    weight: float = field(default=0.1, metadata=ALWAYS)
    """w in r = r_task + w * r_VLM (the paper grid-searches 0.01, 0.1, 0.5)."""
    render_every: int = field(default=9, metadata=ALWAYS)
    """T_render: film one of every this many finished episodes."""
    segment_length: int = field(default=64, metadata=ALWAYS)
    """T_video: steps per video segment."""
    segment_stride: int = field(default=64, metadata=ALWAYS)
    """Steps between segment starts (64: non-overlapping)."""
    frame_align: str = field(default="start", metadata=ALWAYS)
    """Frames of a segment: start (steps 0, 8, ..., 56 of 64, as MVR's code), middle (3, 11, ..., 59) or center."""
    update_every: int = field(default=100_000, metadata=ALWAYS)
    """T_update: environment steps between refits of f (the buffer is relabeled after each)."""
    dataset_size: int = field(default=20_000, metadata=ALWAYS)
    """Capacity of the segment dataset D (oldest out first)."""
    reference_k: int = field(default=10, metadata=ALWAYS)
    """Size k of the reference set D_ref (top-k state sequences by video-text similarity)."""
    hidden: int = field(default=512, metadata=ALWAYS)
    """Hidden width of g_state."""
    embed_dim: int = field(default=512, metadata=ALWAYS)
    """Output width of g_state and of g_rel."""
    lr: float = field(default=5e-4, metadata=ALWAYS)
    """AdamW learning rate of the relevance model."""
    weight_decay: float = field(default=1e-3, metadata=ALWAYS)
    """AdamW weight decay of the relevance model."""
    batch_pairs: int = field(default=256, metadata=ALWAYS)
    """Independent pairs per step if segments_per_batch is 0; an epoch is pairs_per_epoch/batch_pairs steps."""
    segments_per_batch: int = field(default=24, metadata=ALWAYS)
    """Segments per gradient step, all their pairs in the loss (24: 276 pairs); 0: batch_pairs independent pairs."""
    pairs_per_epoch: int = field(default=12_800, metadata=ALWAYS)
    """Pairs per epoch (steps = pairs_per_epoch / batch_pairs), capped at one pass over the distinct pairs."""
    max_epochs: int = field(default=10_000, metadata=ALWAYS)
    """Upper bound on epochs per fit (the code's loop bound; early stopping ends a fit long before)."""
    patience: int = field(default=5, metadata=ALWAYS)
    """Epochs without validation improvement before stopping (counted once min_updates is reached)."""
    min_updates: int = field(default=10_000, metadata=since(0))
    """Gradient steps of f, counted over all fits of a run, before early stopping may end a fit (the code's
    n_min_updates: its first fit runs at least 200 epochs of 50 steps); 0: early stopping from the first epoch."""
    val_fraction: float = field(default=0.05, metadata=ALWAYS)
    """Held-out fraction of D's state sequences for early stopping and diagnostics."""
    min_segments: int = field(default=8, metadata=ALWAYS)
    """Segments D must hold before the first fit."""
    score_scale: float = field(default=100.0, metadata=ALWAYS)
    """Multiplier of psi differences in h_vid = sigma(scale * (psi_i - psi_j)): 100, the code's (a contrastive
    VLM's logit scale, which makes cosine differences Bradley-Terry log-odds); 1: the paper's text."""
    temperature: float = field(default=0.1, metadata=since(1.0))
    """tau, dividing f differences in L_matching's logits (f_i - f_j) / tau and in eq. (9)'s
    log sigma((f(s) - f(s')) / tau): 0.1, the code's; 1: the paper's text."""
    reward_clip: float = field(default=5.0, metadata=since(0.0))
    """Each reference term of w * r_VLM is clipped to [-reward_clip, reward_clip] (the code's (-5, 5));
    0: no clip (the paper's text)."""
    states_per_segment: int = field(default=0, metadata=ALWAYS)
    """States per segment entering its mean during training (0: all; fewer is faster on CPU)."""
    table_points: int = field(default=4097, metadata=ALWAYS)
    """Grid points of the tabulated r_VLM = G(f) over [-1, 1]."""
    views: tuple[str, ...] = field(default=(), metadata=ALWAYS)
    """Views to draw from (empty: the task rig's four azimuth views); variants override."""
    device: str = field(default="auto", metadata=ALWAYS)
    """Torch device for fitting f: ``auto`` (cuda if available), ``cpu``, ``cuda`` or ``cuda:N``."""

    def validate(self) -> None:
        device_name(self)
        check_frame_align(self)
        if self.segments_per_batch == 1 or self.segments_per_batch < 0:
            raise ConfigError(f"mvr.segments_per_batch must be 0 (independent pairs) or >= 2, "
                              f"got {self.segments_per_batch}")
        positive(self, "render_every", "segment_length", "segment_stride", "update_every", "dataset_size",
                  "reference_k", "hidden", "embed_dim", "batch_pairs", "pairs_per_epoch", "max_epochs", "patience",
                  "min_segments", "table_points")
        in_range(self, "val_fraction", 0.0, 0.5)
        if self.min_segments < 4:
            raise ConfigError(f"mvr.min_segments must be >= 4 (pairs and a validation split), got {self.min_segments}")
        in_range(self, "lr", 0.0, 1.0, low_open=True)
        non_negative(self, "weight", "weight_decay", "states_per_segment")
        positive_number(self, "score_scale", "temperature")
        non_negative(self, "reward_clip", "min_updates")
        at_most(self, 10**8, "min_updates", "max_epochs")
        at_most(self, MAX_SIZE, "dataset_size")
        at_most(self, MAX_WIDTH, "hidden", "embed_dim")
        at_most(self, MAX_BATCH, "batch_pairs", "segments_per_batch", "table_points")
        if self.table_points < 2:
            raise ConfigError(f"mvr.table_points must be >= 2 (a grid over [-1, 1]), got {self.table_points}")
        for name in ("reference_k", "min_segments"):
            if getattr(self, name) > self.dataset_size:
                raise ConfigError(f"mvr.{name} ({getattr(self, name)}) must be <= mvr.dataset_size "
                                  f"({self.dataset_size}): D never holds more segments")
