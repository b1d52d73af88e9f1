"""When a method refits its reward: every ``update_every`` environment steps, the one schedule MVR, VLM-RM, RoboCLIP
and FuRL share (and the probe reads to fit a method once)."""

from __future__ import annotations


class RefitCadence:
    """Refits due at steps ``every``, ``2 * every``, ...; a rollout boundary past several due steps refits once and
    the next one is the first due step after it. Checkpointed as one integer (`next_step`)."""

    def __init__(self, every: int) -> None:
        if every < 1:
            raise ValueError(f"a refit cadence needs every >= 1 step, got {every}")
        self.every = every
        self.next_step = every
        """The first step at which the next refit is due."""

    def due(self, step: int) -> bool:
        """Whether a refit is due at ``step``; if so, the next one is scheduled past it."""
        if step < self.next_step:
            return False
        while self.next_step <= step:
            self.next_step += self.every
        return True

    def state_dict(self) -> int:
        return self.next_step

    def load_state_dict(self, next_step: int) -> None:
        self.next_step = int(next_step)
