"""The state-model fields the comparison methods' config sections share, apart from the torch code that fits them
(`methods.common`), so that registering a method's config imports no torch."""

from __future__ import annotations

from dataclasses import dataclass, field

from core.config import MAX_BATCH, MAX_SIZE, MAX_WIDTH, at_most, in_range, non_negative, positive
from core.identity_fields import ALWAYS


@dataclass(frozen=True)
class StateModelFit:
    """The state-model fields every comparison method's section shares (VLM-RM, RoboCLIP, FuRL): one copy.

    The sections inherit it, so the keys stay ``vlm_rm.lr``, ``roboclip.patience``, ...; `fit_regression`
    reads its fitting fields directly from the section.
    """

    update_every: int = field(default=100_000, metadata=ALWAYS)
    """Environment steps between refits of the state model (MVR's T_update); the buffer is relabeled after each."""
    dataset_size: int = field(default=20_000, metadata=ALWAYS)
    """Capacity of the state model's dataset in rows (filmed states; oldest out first)."""
    hidden: int = field(default=512, metadata=ALWAYS)
    """Hidden width of the state model (two hidden ReLU layers, like MVR's g_state)."""
    lr: float = field(default=5e-4, metadata=ALWAYS)
    """AdamW learning rate of the state model."""
    weight_decay: float = field(default=1e-3, metadata=ALWAYS)
    """AdamW weight decay of the state model."""
    batch_size: int = field(default=256, metadata=ALWAYS)
    """Rows per gradient step of the state model's MSE fit."""
    max_epochs: int = field(default=50, metadata=ALWAYS)
    """Upper bound on passes over the dataset per refit (early stopping usually ends sooner)."""
    patience: int = field(default=5, metadata=ALWAYS)
    """Epochs without validation improvement before stopping."""
    val_fraction: float = field(default=0.05, metadata=ALWAYS)
    """Held-out fraction of the filmed episodes for early stopping."""

    def validate_fit(self, min_name: str) -> None:
        """The checks of the shared fields, and that ``min_name`` (frames or episodes before the first fit) > 0."""
        positive(self, "update_every", "dataset_size", "hidden", "batch_size", "max_epochs", "patience", min_name)
        in_range(self, "val_fraction", 0.0, 0.5)
        in_range(self, "lr", 0.0, 1.0, low_open=True)
        non_negative(self, "weight_decay")
        at_most(self, MAX_SIZE, "dataset_size")
        at_most(self, MAX_WIDTH, "hidden")
        at_most(self, MAX_BATCH, "batch_size")
