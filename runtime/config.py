"""The run's configuration: the run sections, plus the section of the run's method from its registration.

Resolution order (DESIGN.md): dataclass defaults <- agent preset (`AGENT_PRESETS`, by ``agent.name``) <- budget
preset <- config file <- ``--set key=value``.
Every field's one-line docstring is the text that ``harness config`` prints. The method's section
(e.g. ``<section>.weight``) belongs to the method (``methods/<m>/config.py``, registered with it):
`config_class` adds only the chosen method's section, so a run's config (and its id) holds what it uses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, is_dataclass, make_dataclass, replace
from functools import cache
from pathlib import Path
from typing import Any, ClassVar, Literal

from core.config import (
    MAX_BATCH,
    MAX_SIZE,
    ConfigError,
    apply_overrides,
    at_most,
    check_numbers,
    device_name,
    flatten,
    in_range,
    iter_keys,
    layer_widths,
    load_config_file,
    non_negative,
    positive,
    to_dict,
    unknown_key_error,
    writable_dir,
)
from core.registry import UnknownNameError
from methods import METHODS, MethodInfo
from runtime.agent_kinds import AGENTS, agent_names, agent_presets

__all__ = ["AGENT_NAMES", "AGENT_PRESETS", "BUDGETS", "MAX_SEED", "MAX_STEPS", "SMOKE_PRESET", "AgentConfig",
           "CheckpointConfig", "ConfigError", "EnvConfig", "EvalConfig", "LogConfig", "ObsConfig", "RenderConfig",
           "RunConfig", "VlmConfig", "all_keys", "apply_overrides", "check_devices", "config_class", "default_config",
           "from_dict", "parse_view_bias", "resolve_config", "to_dict"]

BUDGETS = ("paper", "smoke", "custom")
MAX_STEPS = 10**9
"""The most environment steps a run may ask for: 100x the largest paper budget (10M steps per humanoid task)."""
MAX_SEED = 2**31 - 1
"""The largest run seed and eval seed offset: their sum (the eval env's seed) stays a valid numpy seed (< 2**32)."""


AGENT_NAMES = agent_names()
"""``agent.name`` choices (``harness list agents`` describes them): the selectable entries of `AGENTS`
(runtime/agent_kinds.py, where each agent's facts live); ``ppo`` only comes from a method's AgentSpec."""


@dataclass(frozen=True)
class AgentConfig:
    """The off-policy agent (paper appendix, Table "Hyperparameters of MVR"; other agents: `AGENT_PRESETS`)."""

    SECTION: ClassVar[str] = "agent"

    name: Literal[agent_names()] = "tqc"  # the registry's names when the type is first resolved (core.config)
    """Algorithm: TQC (the paper's), SAC, their SimBa-network versions, CrossQ or CrossQ with SimBa networks
    (``harness list agents``); a name other than tqc/sac starts from its published settings (AGENT_PRESETS)."""
    backend: Literal["sbx", "sb3"] = "sbx"
    """Implementation: SBX (JAX, the paper's) or SB3/sb3-contrib (PyTorch; tqc and sac only)."""
    learning_rate_start: float = 6e-4
    """Learning rate at the first step; decays linearly to ``learning_rate_end`` (SimBa: 1e-4 constant, Lee et al.
    2024; CrossQ: 1e-3 constant, Bhatt et al. 2024)."""
    learning_rate_end: float = 5e-5
    """Learning rate at the last step of the run (crossq agents: must equal ``learning_rate_start``)."""
    batch_size: int = 256
    """Transitions per gradient step (SimBa and CrossQ use 256 too)."""
    buffer_size: int = 1_000_000
    """Replay buffer capacity in transitions (all envs together)."""
    train_every: int = 16
    """Environment transitions (all envs together) between training phases; a multiple of n_envs."""
    gradient_steps: int = 16
    """Gradient steps per training phase (simba agents: 32, SimBa's 2 updates per transition)."""
    tau: float = 0.01
    """Polyak coefficient of the target networks (simba agents: 0.005, SimBa; crossq agents have none)."""
    gamma: float = 0.99
    """Discount factor."""
    use_sde: bool = True
    """Generalised state-dependent exploration (gSDE; off for the simba and crossq agents, as in their papers)."""
    sde_sample_freq: int = 4
    """Vector-env steps between gSDE noise resamples (SB3 semantics)."""
    n_quantiles: int = 50
    """TQC quantiles per critic network."""
    top_quantiles_to_drop_per_net: int = 5
    """TQC quantiles dropped per network when forming the target."""
    net_arch: tuple[int, ...] = (256, 256, 256)
    """Hidden layer widths of the actor, and of the critics unless ``critic_net_arch`` is set; simba agents: one
    residual block per entry (SBX's SimbaResidualBlock, inner width 4x; SimBa's actor: 128, one block)."""
    critic_net_arch: tuple[int, ...] = ()
    """Hidden widths of each critic; empty: ``net_arch`` (SimBa: 512,512, two blocks of 512, Lee et al. 2024;
    CrossQ: 2048,2048, Bhatt et al. 2024, where SBX's default is 1024,1024)."""
    learning_starts: int = 10_000
    """Transitions collected with random actions before training starts (SimBa and CrossQ: 5000)."""
    ent_coef: str = "auto"
    """Entropy coefficient: ``auto`` (learned from 1), ``auto_<init>`` (learned from init; SimBa: auto_0.01) or a
    float as a string, e.g. ``0.1``."""
    target_entropy_scale: float = 1.0
    """Target entropy of the learned coefficient = -scale * action dimension (SAC's heuristic: 1; SimBa: 0.5)."""
    weight_decay: float = 0.0
    """Decoupled weight decay (AdamW) of actor and critic optimisers; 0: Adam, the paper's (SimBa: 1e-2)."""
    adam_beta1: float = 0.9
    """Adam/AdamW beta1 of actor and critic optimisers (beta2 0.999; CrossQ: 0.5, Bhatt et al. 2024)."""
    policy_delay: int = 1
    """Critic updates per actor update (CrossQ: 3, Bhatt et al. 2024; SBX only)."""
    normalize_obs: bool = False
    """Normalise the networks' observations by running mean and variance of the stored ones (SimBa's RSNorm; the
    buffer, r_VLM and relabeling keep raw states; SBX only)."""

    def validate(self) -> None:
        positive(self, "batch_size", "buffer_size", "train_every", "gradient_steps", "n_quantiles", "policy_delay")
        at_most(self, MAX_BATCH, "batch_size")
        at_most(self, MAX_SIZE, "buffer_size")
        at_most(self, MAX_STEPS, "train_every", "learning_starts")
        at_most(self, 10_000, "gradient_steps", "policy_delay")
        at_most(self, 1_000, "n_quantiles")
        in_range(self, "tau", 0.0, 1.0, low_open=True)
        in_range(self, "gamma", 0.0, 1.0)
        in_range(self, "learning_rate_start", 0.0, 1.0, low_open=True)
        in_range(self, "learning_rate_end", 0.0, 1.0)
        in_range(self, "target_entropy_scale", 0.0, 10.0, low_open=True)
        in_range(self, "weight_decay", 0.0, 1.0)
        if not 0.0 <= self.adam_beta1 < 1.0:
            raise ConfigError(f"agent.adam_beta1 must be in [0, 1), got {self.adam_beta1}")
        if self.learning_rate_end > self.learning_rate_start:
            raise ConfigError(f"agent.learning_rate_end ({self.learning_rate_end:g}) must be <= "
                              f"agent.learning_rate_start ({self.learning_rate_start:g}): the rate decays from start "
                              "to end")
        kind = AGENTS.get(self.name) if self.name in AGENTS else None
        if kind is not None and kind.constant_lr and self.learning_rate_end != self.learning_rate_start:
            raise ConfigError(f"agent.name={self.name} keeps a constant learning rate (SBX's CrossQ has no schedule): "
                              f"set agent.learning_rate_end={self.learning_rate_start:g} (= agent.learning_rate_start)")
        if self.backend == "sb3":
            if kind is not None and "sb3" not in kind.backends:
                raise ConfigError(f"agent.name={self.name} needs agent.backend=sbx: SB3 and sb3-contrib have no SimBa "
                                  "networks or CrossQ")
            if self.policy_delay != 1:
                raise ConfigError(f"agent.policy_delay={self.policy_delay} needs agent.backend=sbx: SB3's SAC and "
                                  "sb3-contrib's TQC update the actor at every critic update")
            if self.normalize_obs:
                raise ConfigError("agent.normalize_obs=true needs agent.backend=sbx: the harness normalises the "
                                  "observations of SBX agents only")
        if self.buffer_size < self.batch_size:
            raise ConfigError(f"agent.buffer_size ({self.buffer_size}) must be >= agent.batch_size "
                              f"({self.batch_size}): a batch is drawn from the buffer")
        if self.learning_starts < 0:
            raise ConfigError(f"agent.learning_starts must be >= 0, got {self.learning_starts}")
        if self.sde_sample_freq < -1:
            raise ConfigError(f"agent.sde_sample_freq must be >= 1, or 0 or -1 (resample only at rollout starts); "
                              f"got {self.sde_sample_freq}")
        if not 0 <= self.top_quantiles_to_drop_per_net < self.n_quantiles:
            raise ConfigError(
                f"agent.top_quantiles_to_drop_per_net must be in [0, agent.n_quantiles={self.n_quantiles}), "
                f"got {self.top_quantiles_to_drop_per_net}"
            )
        layer_widths(self, "net_arch", "256,256,256")
        if self.critic_net_arch:
            layer_widths(self, "critic_net_arch", "512,512")
        if self.ent_coef != "auto":
            try:
                value = float(self.ent_coef.removeprefix("auto_"))
            except ValueError:
                raise ConfigError(f"agent.ent_coef must be 'auto' or a positive float, got {self.ent_coef!r}") from None
            if not math.isfinite(value) or value <= 0:
                raise ConfigError(f"agent.ent_coef must be a positive finite float, got {self.ent_coef!r}")


AGENT_PRESETS: dict[str, dict[str, Any]] = agent_presets()
"""The published settings an agent starts from (``agent.<field>`` values; tqc and sac: the dataclass defaults, the
MVR paper's): each `AgentKind.preset` of runtime/agent_kinds.py, with its sources there. Applied after the defaults
and before the budget preset, the config file and ``--set``. The harness around the agent (``env.n_envs`` = 8,
16-transition rollouts, evaluation) stays the paper's for every agent."""


@dataclass(frozen=True)
class EnvConfig:
    """Training environments."""

    SECTION: ClassVar[str] = "env"

    n_envs: int = 8
    """Parallel environments (in-process vector env; seeds seed + rank)."""
    h1_model: Literal["humanoidbench", "menagerie"] = "humanoidbench"
    """Humanoid suite's H1 collision model: ``humanoidbench`` (HumanoidBench's h1_pos: mesh-hull contacts, its
    ankle mesh and inertia) or ``menagerie`` (today's MuJoCo Menagerie unitree_h1); recorded in the env version.
    Other suites ignore it."""
    h1_ankle_mesh: str = ""
    """Explicit path of HumanoidBench's ankle mesh (asset ``humanoidbench/h1_ankle_link.stl``, sha256 checked);
    empty: ``$MVR_HARNESS_ASSETS``, then the copy shipped with the package, then the cache. Not part of a run's
    identity."""

    def validate(self) -> None:
        positive(self, "n_envs")
        at_most(self, 256, "n_envs")


@dataclass(frozen=True)
class EvalConfig:
    """The evaluation protocol: a separate env, deterministic policy, fixed episodes."""

    SECTION: ClassVar[str] = "eval"

    every: int = 100_000
    """Environment steps between evaluations (a final one is added at the end)."""
    episodes: int = 10
    """Episodes per evaluation."""
    deterministic: bool = True
    """Use the policy's mean action."""
    seed_offset: int = 1_000_000
    """Evaluation env seed = run seed + this (disjoint from the training envs' seeds)."""

    def validate(self) -> None:
        positive(self, "every", "episodes")
        at_most(self, MAX_STEPS, "every")
        at_most(self, 10_000, "episodes")
        non_negative(self, "seed_offset")
        at_most(self, MAX_SEED, "seed_offset")


@dataclass(frozen=True)
class CheckpointConfig:
    """Periodic, atomic, resumable checkpoints."""

    SECTION: ClassVar[str] = "checkpoint"

    every: int = 100_000
    """Environment steps between checkpoints (one is also written at the end)."""
    save_buffer: bool = True
    """Include the replay buffer (needed for exact resume; large for paper-scale runs)."""

    def validate(self) -> None:
        positive(self, "every")
        at_most(self, MAX_STEPS, "every")


@dataclass(frozen=True)
class RenderConfig:
    """Offscreen rendering of episodes for VLM methods."""

    SECTION: ClassVar[str] = "render"

    width: int = 224
    """Image width in pixels."""
    height: int = 224
    """Image height in pixels."""
    visual: Literal["fast", "default"] = "fast"
    """MuJoCo visual preset: ``fast`` (no shadows/reflections/multisampling) or ``default``."""
    record: bool = False
    """Write each rendered episode to ``<run>/recordings/*.mcap`` (frames per view, states, scores)."""

    def validate(self) -> None:
        positive(self, "width", "height")
        at_most(self, 4096, "width", "height")


SYNTHETIC_PROGRESS = ("task", "null")


@dataclass(frozen=True)
class VlmConfig:
    """The vision-language backbone shared by VLM reward methods."""

    SECTION: ClassVar[str] = "vlm"

    backbone: str | None = None
    """Backbone name (``harness list backbones``); None uses the method's default."""
    device: str = "auto"
    """Torch device for the backbone: ``auto`` (cuda if available), ``cpu``, ``cuda`` or ``cuda:N``."""
    batch_size: int = 32
    """Clips per encoding batch."""
    weights: str | None = None
    """Explicit weights file; else the environment variable, then the cache."""
    synthetic_bias: str = ""
    """Synthetic backbone only: per-view score bias, e.g. ``az180=0.3,az000=-0.1``."""
    synthetic_noise: float = 0.0
    """Synthetic backbone only: standard deviation of the Gaussian score noise."""
    synthetic_progress: str = "task"
    """Synthetic backbone only: ``task`` (the task's ground-truth progress, CW10's oracle) or ``null`` (U(0, 1)
    per segment, independent of the states: a VLM that knows nothing)."""

    def validate(self) -> None:
        positive(self, "batch_size")
        at_most(self, 4096, "batch_size")
        device_name(self)
        non_negative(self, "synthetic_noise")
        parse_view_bias(self.synthetic_bias)
        if self.synthetic_progress not in SYNTHETIC_PROGRESS:
            raise ConfigError(f"vlm.synthetic_progress must be one of {', '.join(SYNTHETIC_PROGRESS)}, "
                              f"got {self.synthetic_progress!r}")
        if self.backbone is not None:
            check_backbone(self.backbone)


def parse_view_bias(text: str) -> dict[str, float]:
    """``"az180=0.3,az000=-0.1"`` -> ``{"az180": 0.3, "az000": -0.1}`` (synthetic backbone bias per view)."""
    out: dict[str, float] = {}
    for item in filter(None, (t.strip() for t in text.split(","))):
        view, sep, value = item.partition("=")
        try:
            bias = float(value)
        except ValueError:
            bias = math.nan
        if not sep or not view.strip() or not math.isfinite(bias):
            raise ConfigError(f"vlm.synthetic_bias expects view=value pairs with finite values, e.g. "
                              f"az180=0.3,az000=-0.1; got {item!r}")
        out[view.strip()] = bias
    return out


def check_backbone(name: str) -> None:
    """``vlm.backbone`` is registered (or a ``clip:<model>/<tag>``); else a ConfigError listing the valid names."""
    from vlm.backbones import backbone_factory

    try:
        backbone_factory(name)
    except (UnknownNameError, ValueError) as err:
        raise ConfigError(f"vlm.backbone: {err}") from None




@dataclass(frozen=True)
class ObsConfig:
    """What the agent observes: the task's state vector, optionally with a frozen image embedding appended."""

    SECTION: ClassVar[str] = "obs"

    visual: str = ""
    """``<encoder>[:view]``: render the view (default: the rig's ``obs`` view, CW10 ``corner2``) every env step
    and append the encoder's embedding to the state (``harness list encoders``: test, r3m-18/34/50,
    clip:<model>/<tag>); empty: state only. Reward models keep seeing the state part only."""
    weights: str | None = None
    """Explicit weights file of the encoder; else its environment variable, then the cache."""
    device: str = "auto"
    """Torch device of the encoder: ``auto`` (cuda if available), ``cpu``, ``cuda`` or ``cuda:N``."""
    width: int = 224
    """Rendered frame width in pixels (R3M's input is 224; other sizes are resized by the encoder)."""
    height: int = 224
    """Rendered frame height in pixels."""

    def validate(self) -> None:
        positive(self, "width", "height")
        at_most(self, 4096, "width", "height")
        device_name(self)
        if self.visual:
            parse_visual(self.visual)

    @property
    def encoder(self) -> str:
        """The encoder part of ``visual`` ('' when off)."""
        return parse_visual(self.visual)[0] if self.visual else ""

    @property
    def view(self) -> str | None:
        """The view part of ``visual`` (None: the task rig's default observation view)."""
        return parse_visual(self.visual)[1] if self.visual else None


def parse_visual(text: str) -> tuple[str, str | None]:
    """``obs.visual`` -> (encoder, view or None), the encoder checked against the registry; else a ConfigError."""
    from vlm.encoders import encoder_factory, split_visual

    encoder, view = split_visual(text.strip())
    if view is not None and not view.strip():
        raise ConfigError(f"obs.visual={text!r}: empty view after ':'; write <encoder>[:view], e.g. r3m-50:corner2")
    try:
        encoder_factory(encoder)
    except (UnknownNameError, ValueError) as err:
        raise ConfigError(f"obs.visual={text!r}: {err}") from None
    return encoder, view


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


@dataclass(frozen=True)
class LogConfig:
    """Console and TensorBoard output."""

    SECTION: ClassVar[str] = "log"

    tensorboard: bool = True
    """Write TensorBoard scalars under ``<run>/tb``."""
    progress: bool = True
    """Show a progress bar with steps/s and ETA."""



@dataclass(frozen=True)
class RunConfig:
    """One run: (suite, task, method, agent, seed, budget) and every knob of the harness."""

    suite: str = "cw10"
    """Task suite (``harness list suites``)."""
    task: str = "window-close"
    """Task inside the suite (``harness list tasks``)."""
    method: str = "task-only"
    """Reward method (``harness list methods``); its config section is added under its section name."""
    variant: str | None = None
    """Named variant of the method (an ablation, ``harness list variants``), stored in the run directory path."""
    label: str | None = None
    """Sweep label (``w=0.5``, ``agent=sac``): names a swept config difference in the run path and reports."""
    seed: int = 0
    """Run seed: agent, training envs (seed + rank) and evaluation env (seed + eval.seed_offset)."""
    steps: int | None = None
    """Total environment steps; None takes the budget's value (paper: the task's paper budget)."""
    budget: Literal["paper", "smoke", "custom"] = "paper"
    """``paper``: the task's paper budget; ``smoke``: a few thousand steps; ``custom``: ``steps`` given."""
    out: str = "runs"
    """Root directory of run directories."""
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
    obs: ObsConfig = field(default_factory=ObsConfig)
    """The agent's observation (state, or state + frozen image embedding)."""
    log: LogConfig = field(default_factory=LogConfig)
    """Logging."""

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
        check_visual_view(self)
        writable_dir("out", self.out)  # last: a run directory goes there


@cache
def config_class(method: str) -> type[RunConfig]:
    """RunConfig with ``method``'s registered section added as a field (RunConfig itself for a method without)."""
    info = METHODS.info(method)
    if info.config is None:
        return RunConfig
    section = info.section
    assert section is not None
    cls = make_dataclass(
        "RunConfig", [(section, info.config, field(default_factory=info.config))], bases=(RunConfig,), frozen=True,
        namespace={"__doc__": RunConfig.__doc__, "__module__": __name__, "__qualname__": f"RunConfig[{method}]"},
    )
    return cls


def check_devices(cfg: RunConfig) -> None:
    """Every ``device`` field of ``cfg`` (``vlm.device``, a method's) exists on this machine; else a ConfigError.

    Not part of `RunConfig.validate`: a sweep may plan GPU runs on a machine without one (Ray); `train` calls it
    before a run directory is made.
    """
    from core.devices import check_device

    for f in fields(cfg):
        section = getattr(cfg, f.name)
        if is_dataclass(section) and isinstance(getattr(section, "device", None), str):
            check_device(f"{f.name}.device", section.device)


def default_config(method: str = "task-only", **values: Any) -> RunConfig:
    """The defaults of a run of ``method`` (its section included), with top-level ``values`` replaced."""
    return config_class(method)(method=method, **values)


def all_keys() -> list[tuple[str, Any, Any, str]]:
    """Every dotted key: the run's, then each registered method's section (what ``harness config`` lists)."""
    out = iter_keys(RunConfig)
    for info in METHODS.infos():
        if info.config is not None:
            out.extend(iter_keys(info.config, f"{info.section}."))
    return out


def section_owner(key: str) -> str | None:
    """The registered method whose own config section holds ``key`` (``<section>.<field>``), or None."""
    head = key.split(".", 1)[0] if "." in key else ""
    return next((info.name for info in METHODS.infos() if info.section and info.section == head), None)


def apply_run_overrides(cfg: RunConfig, overrides: dict[str, Any]) -> RunConfig:
    """`apply_overrides` whose error for another method's key names that method."""
    known = {k for k, _, _, _ in iter_keys(type(cfg))}
    for key in overrides:
        if key not in known:
            owner = section_owner(key)
            if owner is not None:
                raise unknown_key_error(key, list(known), f" It belongs to method {owner!r}'s section; this run's "
                                                          f"method is {cfg.method!r} (--method {owner} to use it).")
    return apply_overrides(cfg, overrides)


# Budget presets: applied after the defaults and the agent preset, before the file and --set overrides.
SMOKE_PRESET: dict[str, Any] = {
    "steps": 4_000,
    "agent.learning_starts": 1_000,
    "eval.every": 2_000,
    "eval.episodes": 2,
    "checkpoint.every": 2_000,
}


def resolve_config(
    overrides: dict[str, Any] | None = None, config_file: str | Path | None = None, paper_budget: int | None = None
) -> RunConfig:
    """Defaults <- agent preset <- budget preset <- file <- overrides, validated. ``paper_budget`` fills ``steps``."""
    merged: dict[str, Any] = {}
    if config_file is not None:
        merged.update(load_config_file(config_file))
    merged.update(overrides or {})
    method = str(merged.get("method", RunConfig.method))
    try:
        cfg = default_config(method)
    except UnknownNameError as err:
        raise ConfigError(f"method={method!r}: {err}") from None
    agent_name = merged.get("agent.name", cfg.agent.name)
    if isinstance(agent_name, str) and agent_name in AGENTS:  # a bad name fails below, listing the choices
        cfg = apply_overrides(cfg, {f"agent.{k}": v for k, v in AGENTS.get(agent_name).preset.items()})
    budget = merged.get("budget", cfg.budget)
    if budget not in BUDGETS:
        raise ConfigError(f"budget={budget!r} is not valid; choose one of: {', '.join(BUDGETS)}")
    if budget == "smoke":
        cfg = apply_overrides(cfg, SMOKE_PRESET)
    cfg = apply_run_overrides(cfg, {k: v for k, v in merged.items() if k != "method"})
    if "steps" in merged and merged["steps"] is not None and budget == "paper" and "budget" not in merged:
        cfg = replace(cfg, budget="custom")
    if cfg.steps is None:
        if cfg.budget == "custom":
            raise ConfigError("budget=custom needs steps (e.g. --steps 100000)")
        if paper_budget is not None:
            cfg = replace(cfg, steps=paper_budget)
    cfg.validate()
    return cfg


def from_dict(data: dict[str, Any]) -> RunConfig:
    """Inverse of `to_dict`, validating every value (used when resuming from config.json)."""
    flat = flatten(data)
    method = str(flat.pop("method", RunConfig.method))
    return apply_run_overrides(default_config(method), flat)


VIEW_FIELDS = ("view", "views")
"""Method-section fields that name camera views of the task's rig (a str or a tuple of them)."""


def check_views(cfg: RunConfig, task: Any) -> None:
    """Every view the run's method section names (``<section>.view``/``.views``) exists in the task's rig; else a
    ConfigError naming the key and the rig's views, before anything is built (``obs.visual``'s view is checked
    where the observation layer is configured)."""
    names = task.camera_rig.names()
    named: list[tuple[str, str]] = []
    section = cfg.method_info.section
    if section and (m := cfg.method_config) is not None:
        for f in fields(m):
            if f.name in VIEW_FIELDS:
                value = getattr(m, f.name)
                named += [(f"{section}.{f.name}", v) for v in ((value,) if isinstance(value, str) else value) if v]
    for key, view in named:
        if view not in names:
            raise ConfigError(f"{key}: unknown view {view!r} for {task.key}; its rig has: {', '.join(names)}")
