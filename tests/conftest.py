"""Shared test setup: CPU-only offscreen rendering and quiet, single-threaded JAX."""

import os

os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1")
os.environ.setdefault("JAX_PLATFORMS", "cpu")

import core  # noqa: E402,F401  (selects MUJOCO_GL before anything imports mujoco)


class Killed(Exception):
    """Stands in for a SIGKILL right after a checkpoint was written."""


def train_killed_then_resumed(cfg, monkeypatch):
    """Train ``cfg``, killed right after its first checkpoint, then rerun it; returns the rerun's RunResult."""
    import pytest

    from harness.training import TrainingSession, train

    real = TrainingSession.checkpoint

    def die_after_first(self, step):
        real(self, step)
        raise Killed

    monkeypatch.setattr(TrainingSession, "checkpoint", die_after_first)
    with pytest.raises(Killed):
        train(cfg, log=lambda *_: None)
    monkeypatch.setattr(TrainingSession, "checkpoint", real)
    return train(cfg, log=lambda *_: None)
