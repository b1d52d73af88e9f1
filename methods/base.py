"""The RewardMethod interface and the data a method receives (Episode, Segment, UpdateReport)."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from harness.config import RunConfig
    from tasks.base import TaskSpec


@dataclass
class Episode:
    """One finished training episode of one env worker."""

    index: int
    """Global index of the episode in the run (0, 1, 2, ... in completion order)."""
    env_rank: int
    """Which vector-env worker produced it."""
    observations: np.ndarray
    """float32[T, obs_dim]: the state each action was taken from (s_0 ... s_{T-1})."""
    task_rewards: np.ndarray
    """float32[T]: the environment's reward for each transition."""
    successes: np.ndarray
    """float32[T]: info["success"] per step (zeros where the task has no success flag)."""
    physics: np.ndarray | None = None
    """float64[T, state_dim]: recorded MuJoCo states after each step (for re-rendering), or None."""
    end_step: int = 0
    """The run's env-step counter when the episode finished."""

    @property
    def length(self) -> int:
        return len(self.task_rewards)

    @property
    def task_return(self) -> float:
        return float(self.task_rewards.sum())


@dataclass
class Segment:
    """A T_video-step piece of a rendered episode, seen from one view and scored by the VLM."""

    states: np.ndarray
    """float32[T_video, obs_dim] in time order."""
    view: str
    """Camera view name it was rendered from."""
    embedding: np.ndarray
    """float32[D] L2-normalised video embedding."""
    score: float
    """Video-text similarity psi(o, l)."""
    episode_index: int = -1
    """Episode it came from."""
    start: int = 0
    """First step of the segment inside its episode."""


@dataclass
class UpdateReport:
    """What an update did; ``reward_changed`` triggers relabeling the replay buffer."""

    step: int
    reward_changed: bool
    metrics: dict[str, float] = field(default_factory=dict)


class RewardMethod(ABC):
    """A reward method: r = r_task + weight * reward(states); learns from episodes and rendered segments."""

    name: str = ""
    weight: float = 0.0
    """w in r = r_task + w * r_VLM."""
    shapes_reward: bool = False
    """False lets the harness skip the per-step call entirely (task-only)."""
    task_reward_scale: float = 1.0
    """Multiplier of r_task in the stored reward (0 for VLM-only ablations)."""
    backbone: str | None = None
    """Backbone name the harness builds a `VideoScorer` for (None: the method renders nothing)."""
    backbone_options: dict[str, Any] = {}
    """Extra options for that backbone's factory (RoboCLIP original: S3D's raw dot product)."""
    segment_length: int | None = None
    """Steps per scored clip (None: ``mvr.segment_length``; 1: single frames; 0: one clip per whole episode)."""
    segment_stride: int | None = None
    """Steps between clip starts (None: ``mvr.segment_stride``; 0: the clip length)."""

    def __init__(self, cfg: RunConfig, task: TaskSpec) -> None:
        self.cfg, self.task = cfg, task

    @abstractmethod
    def reward(self, states: np.ndarray) -> np.ndarray:
        """r_VLM of a batch of states float32[B, obs_dim] -> float32[B] (vectorised)."""

    def on_episode(self, episode: Episode) -> None:  # noqa: B027  (optional hook)
        """Called for every finished training episode."""

    def wants_render(self, episode: Episode) -> list[str] | None:
        """The views to render this finished episode from (usually one), or None to skip rendering it."""
        return None

    def on_segments(self, segments: list[Segment]) -> None:  # noqa: B027  (optional hook)
        """Called with the scored segments of a rendered episode."""

    def update(self, step: int) -> UpdateReport | None:
        """Called after every env step batch; refit when due and say whether the reward changed."""
        return None

    def setup(self, agent: Any, scorer: Any) -> None:  # noqa: B027  (optional hook)
        """Called once the agent and the `VideoScorer` (None for methods that render nothing) exist."""

    def episode_bonus(self, episode: Episode) -> float:
        """A reward added to the episode's final transition before it is stored (RoboCLIP); 0 for most methods.

        Called after `on_episode` and `on_segments` of the same episode.
        """
        return 0.0

    @property
    def needs_physics(self) -> bool:
        """Whether episodes must carry recorded physics states (methods that render)."""
        return self.backbone is not None

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to resume: arrays, numbers and nested dicts (saved with numpy/JSON)."""
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:  # noqa: B027  (optional hook)
        """Inverse of `state_dict`."""

    def diagnostics(self) -> dict[str, float]:
        """Scalars for logs and eval rows (e.g. r_VLM statistics)."""
        return {}
