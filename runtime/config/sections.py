"""The run's sections other than the agent's (``env``, ``eval``, ``checkpoint``, ``render``, ``vlm``, ``obs``,
``log``), their parsers, and the step and seed bounds they share with the run. A suite's or a backbone's own options
are its section (`core.config_sections`), not fields here."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar, Literal

from core.config import ConfigError, at_most, device_name, non_negative, positive
from core.identity_fields import ALWAYS
from core.registry import UnknownNameError
from vlm.backbones import backbone_factory  # (no torch) registers the backbones, and their sections, before any config

MAX_STEPS = 10**9
"""The most environment steps a run may ask for: 100x the largest paper budget (10M steps per humanoid task)."""
MAX_SEED = 2**31 - 1
"""The largest run seed and eval seed offset: their sum (the eval env's seed) stays a valid numpy seed (< 2**32)."""


@dataclass(frozen=True)
class EnvConfig:
    """Training environments."""

    SECTION: ClassVar[str] = "env"

    n_envs: int = field(default=8, metadata=ALWAYS)
    """Parallel environments (in-process vector env; seeds seed + rank)."""

    def validate(self) -> None:
        positive(self, "n_envs")
        at_most(self, 256, "n_envs")


@dataclass(frozen=True)
class EvalConfig:
    """The evaluation protocol: a separate env, deterministic policy, fixed episodes."""

    SECTION: ClassVar[str] = "eval"

    every: int = field(default=100_000, metadata=ALWAYS)
    """Environment steps between evaluations (a final one is added at the end)."""
    episodes: int = field(default=10, metadata=ALWAYS)
    """Episodes per evaluation."""
    deterministic: bool = field(default=True, metadata=ALWAYS)
    """Use the policy's mean action."""
    seed_offset: int = field(default=1_000_000, metadata=ALWAYS)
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

    every: int = field(default=100_000, metadata=ALWAYS)
    """Environment steps between checkpoints (one is also written at the end)."""
    save_buffer: bool = field(default=True, metadata=ALWAYS)
    """Include the replay buffer (needed for exact resume; large for paper-scale runs)."""

    def validate(self) -> None:
        positive(self, "every")
        at_most(self, MAX_STEPS, "every")


@dataclass(frozen=True)
class RenderConfig:
    """Offscreen rendering of episodes for VLM methods."""

    SECTION: ClassVar[str] = "render"

    width: int = field(default=224, metadata=ALWAYS)
    """Image width in pixels."""
    height: int = field(default=224, metadata=ALWAYS)
    """Image height in pixels."""
    visual: Literal["fast", "default"] = field(default="fast", metadata=ALWAYS)
    """MuJoCo visual preset: ``fast`` (no shadows/reflections/multisampling) or ``default``."""
    record: bool = field(default=False, metadata=ALWAYS)
    """Write each rendered episode to ``<run>/recordings/*.mcap`` (frames per view, states, scores)."""

    def validate(self) -> None:
        positive(self, "width", "height")
        at_most(self, 4096, "width", "height")


@dataclass(frozen=True)
class VlmConfig:
    """The vision-language backbone shared by VLM reward methods; a backbone's own options are the section it
    registers (`vlm.backbones.register_backbone`)."""

    SECTION: ClassVar[str] = "vlm"

    backbone: str | None = field(default=None, metadata=ALWAYS)
    """Backbone name (``harness list backbones``); None uses the method's default."""
    device: str = field(default="auto", metadata=ALWAYS)
    """Torch device for the backbone: ``auto`` (cuda if available), ``cpu``, ``cuda`` or ``cuda:N``."""
    batch_size: int = field(default=32, metadata=ALWAYS)
    """Clips per encoding batch."""
    weights: str | None = field(default=None, metadata=ALWAYS)
    """Explicit weights file; else the environment variable, then the cache."""

    def validate(self) -> None:
        positive(self, "batch_size")
        at_most(self, 4096, "batch_size")
        device_name(self)
        if self.backbone is not None:
            check_backbone(self.backbone)


def check_backbone(name: str) -> None:
    """``vlm.backbone`` is registered (or a ``clip:<model>/<tag>``); else a ConfigError listing the valid names."""
    try:
        backbone_factory(name)
    except (UnknownNameError, ValueError) as err:
        raise ConfigError(f"vlm.backbone: {err}") from None


@dataclass(frozen=True)
class ObsConfig:
    """What the agent observes: the task's state vector, optionally with a frozen image embedding appended."""

    SECTION: ClassVar[str] = "obs"

    visual: str = field(default="", metadata=ALWAYS)
    """``<encoder>[:view]``: render the view (default: the rig's ``obs`` view, CW10 ``corner2``) every env step
    and append the encoder's embedding to the state (``harness list encoders``: test, r3m-18/34/50,
    clip:<model>/<tag>); empty: state only. Reward models keep seeing the state part only."""
    weights: str | None = field(default=None, metadata=ALWAYS)
    """Explicit weights file of the encoder; else its environment variable, then the cache."""
    device: str = field(default="auto", metadata=ALWAYS)
    """Torch device of the encoder: ``auto`` (cuda if available), ``cpu``, ``cuda`` or ``cuda:N``."""
    width: int = field(default=224, metadata=ALWAYS)
    """Rendered frame width in pixels (R3M's input is 224; other sizes are resized by the encoder)."""
    height: int = field(default=224, metadata=ALWAYS)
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


WANDB_NAME_CHARS = "/\\#?%:"
"""Characters W&B refuses in a project name."""


@dataclass(frozen=True)
class LogConfig:
    """Console, TensorBoard and (optional) Weights & Biases output; no field enters a run's identity."""

    SECTION: ClassVar[str] = "log"

    tensorboard: bool = True
    """Write TensorBoard scalars under ``<run>/tb``."""
    progress: bool = True
    """Show a progress bar with steps/s and ETA."""
    every: int = 4000
    """Environment steps between scalar dumps (rollout/*, time/*, train/*, method/r_vlm_*; at the first step at or
    after each multiple): one CW10 episode per env at 8 envs, 250 points in a 1M-step run, 2500 in a 10M one."""
    wandb: bool = False
    """Also log to Weights & Biases under ``<run>/wandb`` (``pip install 'mvr-harness[wandb]'``): the config, the
    scalars of TensorBoard and the evaluation rows; a resume continues the same W&B run."""
    wandb_project: str = "mvr-harness"
    """W&B project."""
    wandb_entity: str = ""
    """W&B entity (user or team); empty: your default entity."""
    wandb_group: str = ""
    """W&B group of the run (e.g. a sweep's name); empty: none."""
    wandb_mode: Literal["offline", "online", "disabled"] = "offline"
    """``offline``: write locally, upload later with ``wandb sync <run>/wandb/offline-run-*``; ``online``: stream
    (needs ``wandb login``); ``disabled``: no W&B (nor its import) with ``wandb`` on."""

    def validate(self) -> None:
        positive(self, "every")
        at_most(self, MAX_STEPS, "every")
        if not self.wandb_project.strip() or any(c in self.wandb_project for c in WANDB_NAME_CHARS):
            raise ConfigError(f"log.wandb_project must be a non-empty name without any of {WANDB_NAME_CHARS}, got "
                              f"{self.wandb_project!r}")
        for name in ("wandb_project", "wandb_entity", "wandb_group"):
            if len(getattr(self, name)) > 128:
                raise ConfigError(f"log.{name} must be at most 128 characters (W&B's limit), got "
                                  f"{len(getattr(self, name))}")
