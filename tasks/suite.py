"""`Suite`: everything about a task suite in one registration (its tasks, config section, headline metric, VLM-RM's
baseline prompt, probe behaviours), so nothing outside ``tasks/<suite>/`` names a suite.

A suite package builds one `Suite` and ``tasks`` registers it (`tasks.register_suite`); a test or a user's own
package can register another at run time the same way.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any, Literal, Protocol

import numpy as np

from tasks.base import TaskSpec

Policy = Callable[[np.ndarray, bool], np.ndarray]
"""``policy(obs, succeeded) -> action`` in [-1, 1]; ``succeeded``: the last step's success flag."""

PROBE_FORMAT = 1
"""Version of the probe's cached file layout and of its generators: a change makes new cache keys."""


class ExpertFactory(Protocol):
    """A suite's scripted expert of a task: holds still from its first success (or step ``stop_at``) on."""

    def __call__(self, task: TaskSpec, rng: np.random.Generator, *, noise: float = 0.0,
                 stop_at: int | None = None) -> Policy: ...


@dataclass(frozen=True)
class ProbeRecipe:
    """Which episodes a task's probe set holds (a suite declares its default in `ProbeKit.recipe`)."""

    experts: int = 3
    """Successful scripted-expert episodes (seeds tried in turn from ``seed``; failed tries are kept as
    ``expert-failed`` near misses); needs the suite's `ProbeKit.expert`."""
    expert_tries: int = 12
    """At most this many seeds are tried for the experts."""
    stops: tuple[float, ...] = (0.3, 0.6, 0.9)
    """The expert stopped at these fractions of its first-success step (partial progress, near misses)."""
    stopped_seeds: int = 2
    """On the first this-many expert seeds."""
    noises: tuple[float, ...] = (0.5, 1.5)
    """Gaussian action-noise levels of the noisy expert (a suite without one: of the pose hold)."""
    noisy_seeds: int = 2
    """Episodes per noise level."""
    random: int = 3
    """Uniform-random-action episodes."""
    passive: int = 0
    """Zero-action episodes (a suite with a pose hold)."""
    holds: int = 0
    """Pose-hold episodes (needs the suite's `ProbeKit.hold`)."""
    seed: int = 1000
    """First env seed (probe seeds stay clear of training seeds 0, 1, 2, ... and their eval offsets)."""
    max_steps: int | None = None
    """Steps per episode (None: the task's own episode length; shorter: tests)."""

    def key(self, task: TaskSpec) -> str:
        """The cache key of this recipe on ``task`` (16 hex digits)."""
        text = json.dumps({"format": PROBE_FORMAT, "task": task.key, "env": task.env_version, **asdict(self)},
                          sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class ProbeKit:
    """What a suite gives the reward probe (`harness probe`): its default recipe and the behaviours it can play."""

    recipe: ProbeRecipe = ProbeRecipe()
    """The suite's default probe recipe."""
    expert: ExpertFactory | None = None
    """A scripted expert (an expert-led set: experts, the expert stopped early, the noisy expert, random)."""
    hold: Callable[[TaskSpec, Any], np.ndarray] | None = None
    """``hold(task, model) -> action`` holding the task's start pose (a hold-led set: passive, hold, the noisy hold,
    random), where the suite has no expert."""
    note: str = ""
    """What a reader of the probe's report should know about this suite's sets (a weaker set, ...)."""


@dataclass(frozen=True)
class Suite:
    """A task suite's registration: its tasks and every fact the harness asks about it."""

    name: str
    """Suite name (``cw10``, ``humanoid``): the ``suite`` of a run and the first part of its directory."""
    description: str
    """One line for ``harness list suites``."""
    tasks: tuple[TaskSpec, ...]
    """Its tasks in canonical (table) order; each ``TaskSpec.suite`` is ``name``."""
    metric: Literal["return", "success"]
    """The headline metric of its reports and sweeps: final-step success rate or episode return."""
    baseline_prompt: str
    """The generic description of its agent (VLM-RM's baseline prompt b, ``a humanoid robot``)."""
    config: type | None = None
    """Its config section (a frozen dataclass whose ``SECTION`` names the dotted prefix), handed to each task's
    `TaskSpec.configure`; None: the suite has no options."""
    probe: ProbeKit | None = None
    """What the reward probe plays on its tasks; None: the probe refuses the suite, saying so."""

    def __post_init__(self) -> None:
        wrong = [t.key for t in self.tasks if t.suite != self.name]
        if wrong:
            raise ValueError(f"suite {self.name!r}: tasks of another suite: {', '.join(wrong)}")

    @property
    def section(self) -> str | None:
        """Its config section's key prefix (``humanoid``), or None."""
        return None if self.config is None else str(self.config.SECTION)  # type: ignore[attr-defined]
