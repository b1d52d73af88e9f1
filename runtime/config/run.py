"""`RunConfig`: the run's top-level keys and its sections; `config_class` adds the chosen method's registered
section (so a run's config, and its id, holds only what it uses) and the sections suites and backbones register
(`core.config_sections.SECTIONS`: ``humanoid.*``, a backbone's options)."""

from __future__ import annotations

from dataclasses import dataclass, field, fields, is_dataclass, make_dataclass
from functools import cache
from typing import Any, Literal

import tasks  # (first: registers the suites, and their sections, before any config class is built: run ids)
from core.config import ConfigError, check_numbers, writable_dir
from core.config_sections import SECTIONS
from core.identity_fields import ALWAYS, NEVER, only_when, since
from core.registry import UnknownNameError
from methods import METHODS, MethodInfo
from runtime.config.agent import AgentConfig
from runtime.config.sections import (
    MAX_SEED,
    MAX_STEPS,
    CheckpointConfig,
    EnvConfig,
    EvalConfig,
    LogConfig,
    ObsConfig,
    RenderConfig,
    VlmConfig,
)


@dataclass(frozen=True)
class RunConfig:
    """One run: (suite, task, method, agent, seed, budget) and every knob of the harness."""

    suite: str = field(default="cw10", metadata=ALWAYS)
    """Task suite (``harness list suites``)."""
    task: str = field(default="window-close", metadata=ALWAYS)
    """Task inside the suite (``harness list tasks``)."""
    method: str = field(default="task-only", metadata=ALWAYS)
    """Reward method (``harness list methods``); its config section is added under its section name."""
    variant: str | None = field(default=None, metadata=ALWAYS)
    """Named variant of the method (an ablation, ``harness list variants``), stored in the run directory path."""
    label: str | None = field(default=None, metadata=ALWAYS)
    """Sweep label (``w=0.5``, ``agent=sac``): names a swept config difference in the run path and reports."""
    seed: int = field(default=0, metadata=ALWAYS)
    """Run seed: agent, training envs (seed + rank) and evaluation env (seed + eval.seed_offset)."""
    steps: int | None = field(default=None, metadata=ALWAYS)
    """Total environment steps; None takes the budget's value (paper: the task's paper budget)."""
    budget: Literal["paper", "smoke", "custom"] = field(default="paper", metadata=ALWAYS)
    """``paper``: the task's paper budget; ``smoke``: a few thousand steps; ``custom``: ``steps`` given."""
    out: str = field(default="runs", metadata=NEVER)
    """Root directory of run directories."""
    reward_from: str = field(default="", metadata=since(""))
    """A fitted reward to start from and keep (``harness probe --save-reward DIR`` writes ``DIR/<suite>/<task>``):
    the method's state is loaded before training and never updated, so its reward acts from step 0 and nothing is
    refitted, filmed or relabeled (the oracle ladder's frozen arm). Empty: the method learns online."""
    agent: AgentConfig = field(default_factory=AgentConfig)
    """The agent."""
    env: EnvConfig = field(default_factory=EnvConfig)
    """Training environments."""
    eval: EvalConfig = field(default_factory=EvalConfig)
    """Evaluation protocol."""
    checkpoint: CheckpointConfig = field(default_factory=CheckpointConfig)
    """Checkpointing."""
    render: RenderConfig = field(default_factory=RenderConfig)
    """Rendering for VLM methods."""
    vlm: VlmConfig = field(default_factory=VlmConfig)
    """VLM backbone."""
    obs: ObsConfig = field(default_factory=ObsConfig, metadata=only_when("obs.visual"))
    """The agent's observation (state, or state + frozen image embedding); in a run's identity only with
    ``obs.visual`` set."""
    log: LogConfig = field(default_factory=LogConfig, metadata=NEVER)
    """Logging (never in a run's identity)."""

    def section(self, name: str) -> Any:
        """The section ``name`` (a registered suite's or backbone's, e.g. ``humanoid``); a clear error without it."""
        if not hasattr(self, name):
            raise ConfigError(f"this config has no {name!r} section; registered sections: "
                              f"{', '.join(SECTIONS.names()) or '(none)'}")
        return getattr(self, name)

    @property
    def suite_config(self) -> Any:
        """The run's suite's own section (`tasks.suite.Suite.config`, what `TaskSpec.configured` takes), or None."""
        if self.suite not in tasks.SUITES:
            return None
        name = tasks.SUITES.get(self.suite).section
        return None if name is None else self.section(name)

    @property
    def method_info(self) -> MethodInfo:
        """The registration of the run's method."""
        return METHODS.info(self.method)

    @property
    def method_config(self) -> Any:
        """The run's method section (the field its registration's ``section`` names), or None without one."""
        section = self.method_info.section
        return getattr(self, section) if section else None

    def validate(self) -> None:
        check_numbers(self)
        if self.steps is not None and self.steps <= 0:
            raise ConfigError(f"steps must be a positive number of environment steps, got {self.steps}")
        if self.steps is not None and self.steps > MAX_STEPS:
            raise ConfigError(f"steps must be at most {MAX_STEPS:,} (100x the largest paper budget), got "
                              f"{self.steps:,}")
        if self.seed < 0:
            raise ConfigError(f"seed must be >= 0, got {self.seed}")
        if self.seed > MAX_SEED:
            raise ConfigError(f"seed must be at most {MAX_SEED:,} (2**31 - 1), got {self.seed:,}")
        info = self.method_info  # unknown methods fail naming the registered ones
        if info.section and not hasattr(self, info.section):
            raise ConfigError(f"this config has no {info.section!r} section for method {self.method!r}; "
                              f"build it with config_class({self.method!r})")
        for f in fields(self):
            value = getattr(self, f.name)
            if is_dataclass(value) and hasattr(value, "validate"):
                value.validate()
        if self.agent.train_every % self.env.n_envs:
            raise ConfigError(
                f"agent.train_every ({self.agent.train_every}) must be a multiple of env.n_envs ({self.env.n_envs})"
            )
        if self.agent.buffer_size < 2 * self.env.n_envs:
            raise ConfigError(f"agent.buffer_size ({self.agent.buffer_size}) must hold at least two steps of every "
                              f"env (2 x env.n_envs = {2 * self.env.n_envs})")
        for name in ("variant", "label"):
            value = getattr(self, name)
            if value is not None and ("/" in value or not value):
                raise ConfigError(f"{name} must be a non-empty name without '/', got {value!r}")
        info.check_variant(self.variant)
        check_reward_from(self)
        check_visual_view(self)
        writable_dir("out", self.out)  # last: a run directory goes there


def config_class(method: str) -> type[RunConfig]:
    """RunConfig with the registered suite and backbone sections and ``method``'s section added as fields (built
    once per method and set of registered sections)."""
    METHODS.info(method)  # an unknown method fails naming the registered ones
    return _config_class(method, tuple((e.name, e.obj.config) for e in SECTIONS.entries()))


def forget_config_classes() -> None:
    """Drop the built RunConfig classes (a test that registers and unregisters a method under one name)."""
    _config_class.cache_clear()


@cache
def _config_class(method: str, sections: tuple[tuple[str, type], ...]) -> type[RunConfig]:
    info = METHODS.info(method)
    extra = list(sections) + ([(info.section, info.config)] if info.config is not None and info.section else [])
    if not extra:
        return RunConfig
    taken = {f.name for f in fields(RunConfig)}
    for name, _ in extra:
        if name in taken:
            owner = SECTIONS.get(name).owner if name in SECTIONS else f"method {method!r}"
            raise ConfigError(f"config section {name!r} of {owner} clashes with another key of the run's config")
        taken.add(name)
    cls = make_dataclass(
        "RunConfig", [(name, klass, field(default_factory=klass)) for name, klass in extra], bases=(RunConfig,),
        frozen=True,
        namespace={"__doc__": RunConfig.__doc__, "__module__": __name__, "__qualname__": f"RunConfig[{method}]"},
    )
    return cls


def check_reward_from(cfg: RunConfig) -> None:
    """``reward_from`` belongs to a method that has a reward to keep; else a ConfigError. (Whether the file exists is
    checked when the run starts: a sweep may plan runs whose rewards are written later.)"""
    if cfg.reward_from and cfg.method == "task-only":
        raise ConfigError("reward_from: method 'task-only' has no learned reward to start from; use it with a "
                          "VLM method (harness list methods)")


def check_visual_view(cfg: RunConfig) -> None:
    """``obs.visual``'s view exists in the run's task rig (skipped when the task itself is unknown: that fails
    elsewhere, naming the tasks); else a ConfigError listing the rig's views."""
    view = cfg.obs.view
    if view is None:
        return
    from tasks import get_task

    try:
        rig = get_task(cfg.suite, cfg.task).camera_rig
    except (UnknownNameError, KeyError):
        return
    if view not in rig.names():
        raise ConfigError(f"obs.visual={cfg.obs.visual!r}: unknown view {view!r} for {cfg.suite}/{cfg.task}; "
                          f"this rig has: {', '.join(rig.names())}")


def default_config(method: str = "task-only", **values: Any) -> RunConfig:
    """The defaults of a run of ``method`` (its section included), with top-level ``values`` replaced."""
    return config_class(method)(method=method, **values)
