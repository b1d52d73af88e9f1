"""Shared test setup: CPU-only offscreen rendering and quiet, single-threaded JAX; kill/resume and a toy method."""

import os
import tempfile

os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1")
os.environ.setdefault("JAX_PLATFORMS", "cpu")
# JAX's persistent compilation cache: SBX compiles the same programs for every agent a test builds (and for
# every `harness run` subprocess); with the cache, each is compiled once per machine. Same programs, same results.
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", os.path.join(tempfile.gettempdir(), "mvr-harness-test-jax-cache"))
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES", "-1")

import contextlib  # noqa: E402
from collections.abc import Iterator  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from typing import Any, ClassVar  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import core  # noqa: E402,F401  (selects MUJOCO_GL before anything imports mujoco)
from core.config import in_range  # noqa: E402
from methods.base import Episode, RewardMethod, RewardShape, Segment, UpdateReport  # noqa: E402
from tests.tiny_open_clip import open_clip  # noqa: E402,F401  (the tiny open_clip fixture, for every test)


class Killed(Exception):
    """Stands in for a SIGKILL right after a checkpoint was written."""


def train_killed(cfg, monkeypatch, after: int = 1) -> None:
    """Train ``cfg`` and kill it right after its ``after``-th checkpoint (0: at the first, before writing it)."""
    from runtime.session import TrainingSession
    from runtime.training import train

    real = TrainingSession.checkpoint
    count = {"n": 0}

    def dying(self, step):
        if count["n"] >= after:
            raise Killed
        real(self, step)
        count["n"] += 1
        if count["n"] >= after:
            raise Killed

    monkeypatch.setattr(TrainingSession, "checkpoint", dying)
    with pytest.raises(Killed):
        train(cfg, log=lambda *_: None)
    monkeypatch.setattr(TrainingSession, "checkpoint", real)


def train_killed_then_resumed(cfg, monkeypatch, after: int = 1, log=lambda *_: None):
    """`train_killed`, then rerun it; returns the rerun's RunResult."""
    from runtime.training import train

    train_killed(cfg, monkeypatch, after)
    return train(cfg, log=log)


# --- a reward method defined only in the tests (registered by the ``toy`` fixture) ---------------------------


@dataclass(frozen=True)
class ToyConfig:
    """A toy method's section."""

    SECTION: ClassVar[str] = "toy"

    weight: float = 0.5
    """w of eq. (8)."""
    task_scale: float = 0.5
    """Multiplier of r_task."""
    update_every: int = 200
    """Steps between updates (each changes the reward and asks for a relabel)."""
    bonus: float = 0.25
    """End-of-episode reward per finished episode."""

    def validate(self) -> None:
        in_range(self, "task_scale", 0.0, 1.0)


class Toy(RewardMethod):
    """r_VLM = gain * tanh(s_0): the gain grows by one at every update; a fixed bonus ends each episode."""

    @classmethod
    def declared_shape(cls, cfg: Any, task: Any) -> RewardShape:
        c = cfg.method_config
        return RewardShape(weight=c.weight, per_step=True, task_reward_scale=c.task_scale, episode_bonus=True)

    def __init__(self, cfg: Any, task: Any) -> None:
        super().__init__(cfg, task)
        self.gain = 2.0 if cfg.variant == "double" else 1.0
        self.next_update = self.config.update_every
        self.episodes = 0
        self.rng = np.random.default_rng(cfg.seed)

    def reward(self, states: np.ndarray) -> np.ndarray:
        return (self.gain * np.tanh(states[:, 0])).astype(np.float32)

    def on_episode(self, episode: Episode) -> None:
        self.episodes += 1

    def on_segments(self, episode: Episode, segments: list[Segment]) -> None:
        raise AssertionError("the toy method renders nothing")

    def episode_bonus(self, episode: Episode) -> float:
        return self.config.bonus * float(self.rng.uniform())

    def update(self, step: int) -> UpdateReport | None:
        if step < self.next_update:
            return None
        self.next_update += self.config.update_every
        self.gain += 1.0
        return UpdateReport(step, reward_changed=True, metrics={"gain": self.gain})

    def state_dict(self) -> dict[str, Any]:
        return {"gain": self.gain, "next_update": self.next_update, "episodes": self.episodes,
                "rng": self.rng.bit_generator.state}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.gain, self.next_update = float(state["gain"]), int(state["next_update"])
        self.episodes = int(state["episodes"])
        self.rng.bit_generator.state = state["rng"]


@contextlib.contextmanager
def registered_toy() -> Iterator[Any]:
    """The toy method registered as ``toy`` inside the block (for fixtures wider than one test)."""
    from methods import METHODS
    from runtime.config.run import forget_config_classes

    METHODS.register("toy", Toy, config=ToyConfig, variants=("double",), title="Toy",
                     description="a method defined in a test")
    forget_config_classes()
    try:
        yield METHODS.info("toy")
    finally:
        METHODS.unregister("toy")
        forget_config_classes()


@pytest.fixture
def toy():
    """Register the toy method as ``toy`` for one test."""
    with registered_toy() as info:
        yield info


