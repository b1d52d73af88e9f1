"""TaskSpec: everything the harness needs to know about a task, independent of any method."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from core.rendering import CameraRig


def mujoco_handles(env: Any) -> tuple[Any, Any]:
    """(MjModel, MjData) of a gymnasium MuJoCo env, through any wrappers."""
    inner = env.unwrapped
    return inner.model, inner.data


@dataclass(frozen=True)
class TaskSpec:
    """A task of a suite: how to build its env, its prompt, cameras, metric and budgets."""

    suite: str
    """Suite name, e.g. ``cw10`` or ``humanoid``."""
    name: str
    """Task name inside the suite, e.g. ``window-close``."""
    make_env: Callable[..., Any]
    """``make_env(seed, render=False) -> gymnasium.Env``: one seeded env (seed = run seed + rank)."""
    prompt: str
    """The paper's text prompt for the VLM."""
    camera_rig: CameraRig
    """The task's views: four azimuth cameras (MVR) plus named extra cameras."""
    metric: Literal["return", "success"]
    """Headline metric: final-step success rate (MetaWorld) or episode return (humanoid)."""
    episode_steps: int
    """Control steps per episode (truncation)."""
    paper_budget: int
    """Environment steps of a paper-scale run."""
    obs_dim: int
    """Size of the flat observation vector."""
    action_dim: int
    """Size of the action vector (actions in [-1, 1])."""
    success_bar: float | None = None
    """Return that counts as solving the task (humanoid), None where success is a flag."""
    max_return: float | None = None
    """Largest achievable return, for normalised scores."""
    description: str = ""
    """One line for ``harness list tasks``."""
    env_version: str = ""
    """Simulator/environment version string stored with every result."""
    handles: Callable[[Any], tuple[Any, Any]] = mujoco_handles
    """``handles(env) -> (MjModel, MjData)`` for recording and re-rendering physics states."""
    progress: Callable[[np.ndarray], np.ndarray] | None = None
    """Optional ground-truth progress of observations[..., obs_dim] -> [...] (synthetic backbone)."""
    extra: dict[str, Any] = field(default_factory=dict)
    """Suite-specific facts (e.g. the MetaWorld env id)."""
    title: str = ""
    """Row title in report tables (the paper's ``Sit_Simple``); empty: the name."""
    domain: str = ""
    """The benchmark family the task comes from (``metaworld``, ``humanoid``); empty: the suite."""
    group: str = ""
    """The task's group in its suite's tables (humanoid: ``dynamic``, ``static``); tables rule between groups."""
    order: int = 0
    """Row position in the suite's report tables (the paper's table order); ties fall back to the name."""
    configure: Callable[[TaskSpec, Any], TaskSpec] | None = None
    """``configure(spec, options) -> TaskSpec``: the task as its suite's config section (``options``, e.g. the
    humanoid suite's ``h1_model``) builds it; None: the suite has no options. Call it through `configured`."""

    def configured(self, options: Any = None) -> TaskSpec:
        """This task with a run's suite section applied (its ``make_env`` and ``env_version`` follow the options;
        None: the section's defaults); itself where the suite has no options. May raise where an asset is missing."""
        return self if self.configure is None else self.configure(self, options)

    @property
    def key(self) -> str:
        return f"{self.suite}/{self.name}"
