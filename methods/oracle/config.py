"""The oracle-progress method's config section (``oracle.*``)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

from core.config import non_negative
from core.identity_fields import ALWAYS


@dataclass(frozen=True)
class OracleConfig:
    """A diagnostic reward straight from the task's ground-truth progress: no VLM, no learned model."""

    SECTION: ClassVar[str] = "oracle"

    weight: float = field(default=0.1, metadata=ALWAYS)
    """w in r = r_task + w * progress(s) (0.1: MVR's default weight, so it compares with MVR's shaping scale)."""

    def validate(self) -> None:
        non_negative(self, "weight")
