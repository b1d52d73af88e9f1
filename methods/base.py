"""The RewardMethod interface, the data a method receives, and what a method registers with.

This is the only interface the runtime calls: `RewardMethod` (rewards, episodes, segments, updates, state) with
its declarations as data (`Filming`: what it films; `RewardShape`: how its rewards reach the agent; both computed
from the config and task by classmethods, so its registration answers without building it),
`Episode`/`Segment`/`UpdateReport` (what flows between them) and the hooks whose plumbing the runtime owns
(`BatchReward`, `RelaySpec`, `AgentSpec`); a method's registration is `methods.registration.MethodInfo`.
Methods never import the runtime; they read the run's config through the attributes named in `RunView`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from core.config import ConfigError
from methods.cadence import RefitCadence
from methods.run_view import RunView
from tasks.base import TaskSpec

BatchReward = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray]
"""``(obs, next_obs, r_task, success) -> reward`` of a sampled batch (float32[B] each; FuRL's sample-time reward)."""

TextEncoder = Callable[[list[str]], np.ndarray]
"""``prompts -> float32[N, D]`` L2-normalised text embeddings of the run's backbone."""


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
    scene: dict[str, np.ndarray] | None = None
    """What the episode's reset wrote into the model (`core.rendering.Scene`), recorded with ``physics``: frames
    are drawn in it."""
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


@dataclass(frozen=True)
class AgentSpec:
    """An agent other than the run's ``agent.name`` that a method's variant trains (RoboCLIP original: PPO)."""

    kind: str
    """Agent registry name (``ppo``)."""
    options: dict[str, Any] = field(default_factory=dict)
    """Constructor arguments of that agent (PPO: n_steps, batch_size, ...)."""
    rollout_transitions: int = 0
    """Transitions (all envs) between its training phases; runs are whole multiples of it."""


@dataclass
class RelaySpec:
    """A second agent that acts for some envs and learns from the same buffer with its own batch reward (FuRL).

    The harness builds it (an ``agent`` section with ``agent_overrides`` replaced), asks ``acting`` once per
    vector-env step which envs it takes, adds Gaussian noise of ``noise`` (in [-1, 1] action units) to its
    actions, and trains it at the main agent's cadence while ``active()`` is true.
    """

    agent_overrides: dict[str, Any]
    """AgentConfig fields replaced for the second agent (name, learning rates, net_arch, ...)."""
    batch_reward: BatchReward
    """Its reward of every sampled batch."""
    acting: Callable[[bool], np.ndarray]
    """``acting(warmup) -> bool[n_envs]``: the envs it acts for this step (called once per step; advances)."""
    active: Callable[[], bool]
    """Whether it still acts and learns."""
    noise: float = 0.0
    """Standard deviation of the Gaussian noise on its actions, in [-1, 1] units."""
    seed: int = 0
    """Seed of its agent, its buffer view's sampler and its noise."""


@dataclass(frozen=True)
class StateSignal:
    """A per-state quantity a method learns besides its reward (MVR: the relevance f), for ``harness analyze``."""

    symbol: str
    """Its symbol in the method's paper (``f``); tables write it with the method's title, ``f^MVR``."""
    title: str
    """What it is, for table rows (``Learned relevance``)."""
    values: np.ndarray
    """float32[B], one per state asked for."""


@dataclass(frozen=True)
class ReferenceSequence:
    """A state sequence a method compares states against (MVR's D_ref member), for ``harness inspect``."""

    states: np.ndarray
    """float32[T, obs_dim] in time order: observations only (the method keeps no physics states)."""
    score: float
    """Its video-text similarity (aggregated over the views it was seen from)."""
    episode_index: int = -1
    """The training episode it was cut from (-1: unknown); ``recordings/episode_<index>.mcap`` when recorded."""
    start: int = 0
    """Its first step inside that episode."""


FRAME_ALIGNS = ("start", "middle", "center")
"""Where each of a clip's n frames sits in its bin of length L/n: its first step (MVR's code, InternVideo's
``frames2tensor`` demo, RoboCLIP's every-4th), InternVideo's evaluation ``'middle'`` ((first + last) // 2),
or the bin's centre (first + L / 2n). runtime/segments.py computes the indices."""


def check_frame_align(section: Any) -> None:
    """Raise ConfigError unless ``section.frame_align`` is one of `FRAME_ALIGNS`."""
    if section.frame_align not in FRAME_ALIGNS:
        raise ConfigError(f"{section.SECTION}.frame_align must be one of {', '.join(FRAME_ALIGNS)}, "
                          f"got {section.frame_align!r}")


@dataclass(frozen=True)
class Filming:
    """What a method films, declared once: the runtime builds one `VideoScorer` from it and records physics."""

    backbone: str
    """Backbone name the scorer is built for (``vlm.backbone`` overrides it in the method's own choice)."""
    views: tuple[str, ...]
    """Every view the method films from (`RewardMethod.wants_render` picks among them per episode)."""
    segment_length: int = 64
    """Steps per scored clip (64: the paper's T_video; 1: single frames; 0: one clip per whole episode)."""
    segment_stride: int = 64
    """Steps between clip starts (0: the clip length)."""
    frame_align: str = "start"
    """Which step of each frame bin a clip shows (`FRAME_ALIGNS`)."""
    options: dict[str, Any] = field(default_factory=dict)
    """Extra options for the backbone's factory (RoboCLIP original: S3D's raw dot product)."""


@dataclass(frozen=True)
class RewardShape:
    """How a method's rewards reach the agent, declared once (eq. 8 and the comparison methods' forms).

    Stored reward: ``task_reward_scale * r_task + weight * reward(s_t)`` (the second term when ``per_step``),
    plus `RewardMethod.episode_bonus` on an episode's final transition when ``episode_bonus``; with
    ``sample_time`` the agent learns from `RewardMethod.batch_reward` of each sampled batch instead.
    """

    weight: float = 0.0
    """w on the per-step r_VLM."""
    per_step: bool = False
    """Whether ``reward(s_t)`` enters every stored transition (False: never called while training)."""
    task_reward_scale: float = 1.0
    """Multiplier of r_task in the stored reward (0 for VLM-only ablations); always applied."""
    sparse_task_reward: bool = False
    """The env's reward is the success flag (0/1) instead of r_task (tasks with a success flag only)."""
    episode_bonus: bool = False
    """Whether `RewardMethod.episode_bonus` is added to each episode's final transition (RoboCLIP)."""
    sample_time: bool = False
    """Whether `RewardMethod.batch_reward` replaces the stored reward of every sampled batch (FuRL)."""


class NoStepReward(TypeError):
    """Asking a method whose r_VLM never reaches the agent (the baseline, RoboCLIP's episode bonus) for one."""


class RewardMethod:
    """A reward method: declares what it films (`filming`) and how it shapes (`shape`); learns from episodes."""

    name: str = ""
    shape: RewardShape = RewardShape()
    """How its rewards reach the agent: `declared_shape` of the run (a class attribute: its default)."""
    filming: Filming | None = None
    """What it films (`declared_filming` of the run); None: it renders nothing (no backbone is built, no physics
    states are recorded)."""
    cadence: RefitCadence | None = None
    """When it refits (`methods.cadence`), for a method that refits on a schedule; the probe fits it once there."""

    def __init__(self, cfg: RunView, task: TaskSpec) -> None:
        self.cfg, self.task = cfg, task
        self.config: Any = cfg.method_config
        """The method's own config section (``cfg.mvr`` for MVR; None for a method without one)."""
        self.filming = self.declared_filming(cfg, task)
        self.shape = self.declared_shape(cfg, task)

    # --- static declarations: computed from the config and task alone, without building the method ---
    @classmethod
    def declared_filming(cls, cfg: RunView, task: TaskSpec) -> Filming | None:
        """What the method films in this run, from the config and task alone (no model is built or loaded), so the
        registration answers without constructing it; the class attribute `filming` by default."""
        return cls.filming

    @classmethod
    def declared_shape(cls, cfg: RunView, task: TaskSpec) -> RewardShape:
        """How its rewards reach the agent in this run, from the config and task alone (as `declared_filming`);
        the class attribute `shape` by default."""
        return cls.shape

    def reward(self, states: np.ndarray) -> np.ndarray:
        """r_VLM of a batch of states float32[B, obs_dim] -> float32[B] (vectorised). Only a method whose r_VLM
        reaches the agent (``shape.per_step`` or ``shape.sample_time``) has one; nothing asks the others."""
        raise NoStepReward(f"method {self.name!r} has no per-step reward (its shape declares neither per_step "
                                  "nor sample_time), so nothing should ask it for one")

    def on_episode(self, episode: Episode) -> None:  # noqa: B027  (optional hook)
        """Called for every finished training episode."""

    def wants_render(self, episode: Episode) -> list[str] | None:
        """The views to render this finished episode from (usually one), or None to skip rendering it."""
        return None

    def on_segments(self, episode: Episode, segments: list[Segment]) -> None:  # noqa: B027  (optional hook)
        """Called with a rendered episode's scored segments, right after `on_episode` of the same episode."""

    def update(self, step: int) -> UpdateReport | None:
        """Called after every env step batch; refit when due and say whether the reward changed."""
        return None

    def setup(self, encode_text: TextEncoder | None) -> None:  # noqa: B027  (optional hook)
        """Called once the backbone exists, with its text encoder (None for methods that render nothing)."""

    def relay_spec(self) -> RelaySpec | None:
        """A second agent the harness should build and drive (FuRL's relay RL), or None."""
        return None

    def episode_bonus(self, episode: Episode) -> float:
        """The reward added to the episode's final transition before it is stored (``shape.episode_bonus``).

        Called after `on_episode` and `on_segments` of the same episode.
        """
        return 0.0

    def batch_reward(self, obs: np.ndarray, next_obs: np.ndarray, r_task: np.ndarray,
                     success: np.ndarray) -> np.ndarray:
        """The reward of a sampled batch (asked only with ``shape.sample_time``; a `BatchReward`), float32[B].

        By default the task reward as stored; a method that declares ``sample_time`` computes its own here."""
        return np.asarray(r_task, np.float32)

    def score_segments(self, segments: list[Segment]) -> np.ndarray:
        """float32[N]: what the method reads from freshly scored segments, before anything it learns (ψ, the
        video-text similarity, by default; VLM-RM: its goal-baseline reward). ``harness probe`` ranks by it."""
        return np.array([s.score for s in segments], np.float32)

    @property
    def needs_physics(self) -> bool:
        """Whether episodes must carry recorded physics states (methods that film)."""
        return self.filming is not None

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to resume: arrays, numbers and nested dicts (saved with numpy/JSON)."""
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:  # noqa: B027  (optional hook)
        """Inverse of `state_dict`."""

    def diagnostics(self) -> dict[str, float]:
        """Scalars for logs and eval rows (e.g. r_VLM statistics)."""
        return {}

    # --- analysis hooks (``harness analyze`` / ``inspect``): read-only views of what the method has learned ---
    def camera_views(self) -> list[str]:
        """Every view this method films from (``filming.views``); [] when it films nothing."""
        return [] if self.filming is None else list(self.filming.views)

    def state_signals(self, states: np.ndarray) -> list[StateSignal]:
        """Named per-state quantities it learns besides `reward` for states float32[B, obs_dim]; [] by default."""
        return []

    def reference_sequences(self) -> list[ReferenceSequence]:
        """The state sequences its reward compares against (MVR's D_ref), best first; [] by default."""
        return []
