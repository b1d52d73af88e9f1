"""Typed, frozen run configuration with the paper's defaults, dotted-key overrides and validation.

Resolution order (DESIGN.md): dataclass defaults <- budget preset <- config file <- ``--set key=value``.
Every field's one-line docstring is the text that ``harness config`` prints.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import json
import tomllib
import types
import typing
from dataclasses import dataclass, field, fields, is_dataclass, replace
from functools import cache
from pathlib import Path
from typing import Any, Literal, get_args, get_origin


class ConfigError(ValueError):
    """A bad configuration key or value; the message names the key and what would be valid."""


BUDGETS = ("paper", "smoke", "custom")


@dataclass(frozen=True)
class AgentConfig:
    """The off-policy agent (paper appendix, Table "Hyperparameters of MVR")."""

    name: Literal["tqc", "sac"] = "tqc"
    """Algorithm: TQC (the paper's) or SAC (the algorithms ablation)."""
    backend: Literal["sbx", "sb3"] = "sbx"
    """Implementation: SBX (JAX, the paper's) or SB3/sb3-contrib (PyTorch)."""
    learning_rate_start: float = 6e-4
    """Learning rate at the first step; decays linearly to ``learning_rate_end``."""
    learning_rate_end: float = 5e-5
    """Learning rate at the last step of the run."""
    batch_size: int = 256
    """Transitions per gradient step."""
    buffer_size: int = 1_000_000
    """Replay buffer capacity in transitions (all envs together)."""
    train_every: int = 16
    """Environment transitions (all envs together) between training phases; a multiple of n_envs."""
    gradient_steps: int = 16
    """Gradient steps per training phase."""
    tau: float = 0.01
    """Polyak coefficient of the target networks."""
    gamma: float = 0.99
    """Discount factor."""
    use_sde: bool = True
    """Generalised state-dependent exploration (gSDE)."""
    sde_sample_freq: int = 4
    """Vector-env steps between gSDE noise resamples (SB3 semantics)."""
    n_quantiles: int = 50
    """TQC quantiles per critic network."""
    top_quantiles_to_drop_per_net: int = 5
    """TQC quantiles dropped per network when forming the target."""
    net_arch: tuple[int, ...] = (256, 256, 256)
    """Hidden layer widths of actor and critics."""
    learning_starts: int = 10_000
    """Transitions collected with random actions before training starts."""
    ent_coef: str = "auto"
    """Entropy coefficient: ``auto`` (learned) or a float as a string, e.g. ``0.1``."""

    def validate(self) -> None:
        _positive(self, "batch_size", "buffer_size", "train_every", "gradient_steps", "n_quantiles")
        _in_range(self, "tau", 0.0, 1.0, low_open=True)
        _in_range(self, "gamma", 0.0, 1.0)
        _in_range(self, "learning_rate_start", 0.0, 1.0, low_open=True)
        _in_range(self, "learning_rate_end", 0.0, 1.0)
        if self.learning_starts < 0:
            raise ConfigError(f"agent.learning_starts must be >= 0, got {self.learning_starts}")
        if not 0 <= self.top_quantiles_to_drop_per_net < self.n_quantiles:
            raise ConfigError(
                f"agent.top_quantiles_to_drop_per_net must be in [0, agent.n_quantiles={self.n_quantiles}), "
                f"got {self.top_quantiles_to_drop_per_net}"
            )
        if not self.net_arch or any(w <= 0 for w in self.net_arch):
            raise ConfigError(f"agent.net_arch must be positive layer widths, e.g. 256,256,256; got {self.net_arch}")
        if self.ent_coef != "auto":
            try:
                value = float(self.ent_coef.removeprefix("auto_"))
            except ValueError:
                raise ConfigError(f"agent.ent_coef must be 'auto' or a positive float, got {self.ent_coef!r}") from None
            if value <= 0:
                raise ConfigError(f"agent.ent_coef must be positive, got {self.ent_coef!r}")


@dataclass(frozen=True)
class EnvConfig:
    """Training environments."""

    n_envs: int = 8
    """Parallel environments (in-process vector env; seeds seed + rank)."""

    def validate(self) -> None:
        _positive(self, "n_envs")


@dataclass(frozen=True)
class EvalConfig:
    """The evaluation protocol: a separate env, deterministic policy, fixed episodes."""

    every: int = 100_000
    """Environment steps between evaluations (a final one is added at the end)."""
    episodes: int = 10
    """Episodes per evaluation."""
    deterministic: bool = True
    """Use the policy's mean action."""
    seed_offset: int = 1_000_000
    """Evaluation env seed = run seed + this (disjoint from the training envs' seeds)."""

    def validate(self) -> None:
        _positive(self, "every", "episodes")


@dataclass(frozen=True)
class CheckpointConfig:
    """Periodic, atomic, resumable checkpoints."""

    every: int = 100_000
    """Environment steps between checkpoints (one is also written at the end)."""
    save_buffer: bool = True
    """Include the replay buffer (needed for exact resume; large for paper-scale runs)."""

    def validate(self) -> None:
        _positive(self, "every")


@dataclass(frozen=True)
class RenderConfig:
    """Offscreen rendering of episodes for VLM methods."""

    width: int = 224
    """Image width in pixels."""
    height: int = 224
    """Image height in pixels."""
    visual: Literal["fast", "default"] = "fast"
    """MuJoCo visual preset: ``fast`` (no shadows/reflections/multisampling) or ``default``."""
    record: bool = False
    """Write each rendered episode to ``<run>/recordings/*.mcap`` (frames per view, states, scores)."""

    def validate(self) -> None:
        _positive(self, "width", "height")


@dataclass(frozen=True)
class VlmConfig:
    """The vision-language backbone shared by VLM reward methods."""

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

    def validate(self) -> None:
        _positive(self, "batch_size")
        _device_check(self, "vlm")


@dataclass(frozen=True)
class MvrConfig:
    """MVR (paper section 4 and appendix Table "Hyperparameters of MVR")."""

    weight: float = 0.1
    """w in r = r_task + w * r_VLM (the paper grid-searches 0.01, 0.1, 0.5)."""
    render_every: int = 9
    """T_render: film one of every this many finished episodes."""
    segment_length: int = 64
    """T_video: steps per video segment."""
    segment_stride: int = 64
    """Steps between segment starts (64: non-overlapping)."""
    update_every: int = 100_000
    """T_update: environment steps between refits of f (the buffer is relabeled after each)."""
    dataset_size: int = 20_000
    """Capacity of the segment dataset D (oldest out first)."""
    reference_k: int = 10
    """Size k of the reference set D_ref (top-k state sequences by video-text similarity)."""
    hidden: int = 512
    """Hidden width of g_state."""
    embed_dim: int = 512
    """Output width of g_state and of g_rel."""
    lr: float = 5e-4
    """AdamW learning rate of the relevance model."""
    weight_decay: float = 1e-3
    """AdamW weight decay of the relevance model."""
    batch_pairs: int = 256
    """Independent pairs per step if segments_per_batch is 0; an epoch is pairs_per_epoch/batch_pairs steps."""
    segments_per_batch: int = 24
    """Segments per gradient step, all their pairs in the loss (24: 276 pairs); 0: batch_pairs independent pairs."""
    pairs_per_epoch: int = 12_800
    """Pairs per epoch (steps = pairs_per_epoch / batch_pairs), capped at one pass over the distinct pairs."""
    max_epochs: int = 50
    """Upper bound on epochs per update (early stopping usually ends sooner)."""
    patience: int = 5
    """Epochs without validation improvement before stopping."""
    val_fraction: float = 0.05
    """Held-out fraction of D's state sequences for early stopping and diagnostics."""
    min_segments: int = 8
    """Segments D must hold before the first fit."""
    score_scale: float = 1.0
    """Multiplier of psi differences in h_vid = sigma(scale * (psi_i - psi_j)); 1 in the paper, 100 in its code."""
    states_per_segment: int = 0
    """States per segment entering its mean during training (0: all; fewer is faster on CPU)."""
    table_points: int = 4097
    """Grid points of the tabulated r_VLM = G(f) over [-1, 1]."""
    views: tuple[str, ...] = ()
    """Views to draw from (empty: the task rig's four azimuth views); variants override."""
    device: str = "auto"
    """Torch device for fitting f: ``auto`` (cuda if available), ``cpu``, ``cuda`` or ``cuda:N``."""

    def validate(self) -> None:
        _device_check(self, "mvr")
        if self.segments_per_batch == 1 or self.segments_per_batch < 0:
            raise ConfigError(f"mvr.segments_per_batch must be 0 (independent pairs) or >= 2, "
                              f"got {self.segments_per_batch}")
        _positive(self, "render_every", "segment_length", "segment_stride", "update_every", "dataset_size",
                  "reference_k", "hidden", "embed_dim", "batch_pairs", "pairs_per_epoch", "max_epochs", "patience",
                  "min_segments", "table_points")
        _in_range(self, "val_fraction", 0.0, 0.5)
        if self.min_segments < 4:
            raise ConfigError(f"mvr.min_segments must be >= 4 (pairs and a validation split), got {self.min_segments}")


def _device_check(obj: Any, section: str) -> None:
    if not (obj.device in ("auto", "cpu", "cuda") or obj.device.startswith("cuda:")):
        raise ConfigError(f"{section}.device must be auto, cpu, cuda or cuda:N; got {obj.device!r}")


def _state_model_checks(obj: Any, min_name: str) -> None:
    """The checks every state reward model section shares (VLM-RM, RoboCLIP's fraction mode, FuRL)."""
    _positive(obj, "update_every", "dataset_size", "hidden", "batch_size", "max_epochs", "patience", min_name)
    _in_range(obj, "val_fraction", 0.0, 0.5)
    _in_range(obj, "lr", 0.0, 1.0, low_open=True)


@dataclass(frozen=True)
class VlmRmConfig:
    """VLM-RM (Rocamonde et al.) as the MVR paper ran it: CLIP rewards fitted by a state model, on TQC."""

    weight: float = 0.1
    """w in r = r_task + w * f_VLM-RM(s) (MVR's default: the paper aligns VLM-RM's other settings with MVR)."""
    alpha: float = 0.5
    """Goal-baseline regularisation alpha in [0, 1] (0: the plain CLIP cosine; 0.5 in the VLM-RM repository)."""
    target_prompts: str = ""
    """Target prompts separated by '|' (empty: the task's prompt)."""
    baseline_prompts: str = ""
    """Baseline prompts separated by '|' (empty: the suite's, 'a humanoid robot' or 'a robot gripper')."""
    view: str = ""
    """Camera view to film (empty: the task's single view, cam_default for humanoid, corner2 for CW10)."""
    render_every: int = 9
    """Film one of every this many finished episodes (MVR's T_render)."""
    frame_stride: int = 8
    """Steps between the filmed frames of an episode (8: MVR's budget of 8 frames per 64 steps)."""
    update_every: int = 100_000
    """Environment steps between refits of the state reward model (MVR's T_update); the buffer is relabeled."""
    dataset_size: int = 20_000
    """Capacity of the (state, CLIP reward) dataset in frames (oldest out first)."""
    hidden: int = 512
    """Hidden width of the state reward model (two hidden ReLU layers, like MVR's g_state)."""
    lr: float = 5e-4
    """AdamW learning rate of the state reward model."""
    weight_decay: float = 1e-3
    """AdamW weight decay of the state reward model."""
    batch_size: int = 256
    """Frames per gradient step of the MSE fit."""
    max_epochs: int = 50
    """Upper bound on passes over the dataset per refit (early stopping usually ends sooner)."""
    patience: int = 5
    """Epochs without validation improvement before stopping."""
    val_fraction: float = 0.05
    """Held-out fraction of the filmed episodes for early stopping."""
    min_frames: int = 16
    """Frames the dataset must hold before the first fit."""

    def validate(self) -> None:
        _state_model_checks(self, "min_frames")
        _positive(self, "render_every", "frame_stride")
        _in_range(self, "alpha", 0.0, 1.0)


@dataclass(frozen=True)
class RoboclipConfig:
    """RoboCLIP (Sontakke et al.): the episode video's similarity to the prompt, added at its last transition."""

    weight: float = 1.0
    """Multiplier of the end-of-episode similarity (1: unscaled, as RoboCLIP; the MVR paper gives no weight)."""
    task_reward_scale: float = 1.0
    """Multiplier of r_task (1: task reward added, as the MVR paper ran both variants; 0: the repository's)."""
    view: str = ""
    """Camera view to film (empty: the task's single view, cam_default for humanoid, corner2 for CW10)."""
    render_every: int = 1
    """Film one of every this many episodes (1: all, exact rewards); others get the state model's prediction."""
    model_stride: int = 8
    """Every this many states of a filmed episode enter the state model's dataset (render_every > 1 only)."""
    update_every: int = 100_000
    """Environment steps between refits of the state model (render_every > 1 only)."""
    dataset_size: int = 20_000
    """Capacity of the state model's (state, episode similarity) dataset."""
    hidden: int = 512
    """Hidden width of the state model."""
    lr: float = 5e-4
    """AdamW learning rate of the state model."""
    weight_decay: float = 1e-3
    """AdamW weight decay of the state model."""
    batch_size: int = 256
    """States per gradient step of the MSE fit."""
    max_epochs: int = 50
    """Upper bound on passes over the dataset per refit."""
    patience: int = 5
    """Epochs without validation improvement before stopping."""
    val_fraction: float = 0.05
    """Held-out fraction of the filmed episodes for early stopping."""
    min_episodes: int = 4
    """Filmed episodes the dataset must hold before the first fit."""
    ppo_n_steps: int = 128
    """original (which trains SB3 PPO, not agent.name): PPO steps per env per rollout (the repository's n_steps)."""
    ppo_batch_size: int = 0
    """original: PPO minibatch size (0: n_steps * n_envs, one minibatch per rollout, as the repository)."""
    ppo_n_epochs: int = 1
    """original: PPO epochs per rollout (the repository's)."""
    ppo_ent_coef: float = 0.5
    """original: PPO entropy coefficient (the repository's)."""
    ppo_learning_rate: float = 3e-4
    """original: PPO learning rate (SB3's default, which the repository keeps)."""
    ppo_net_arch: tuple[int, ...] = (64, 64)
    """original: PPO policy and value hidden widths (SB3's default MlpPolicy)."""

    def validate(self) -> None:
        _state_model_checks(self, "min_episodes")
        _positive(self, "render_every", "model_stride", "ppo_n_steps", "ppo_n_epochs")
        if self.ppo_batch_size < 0:
            raise ConfigError(f"roboclip.ppo_batch_size must be >= 0 (0: n_steps * n_envs), got {self.ppo_batch_size}")
        if not self.ppo_net_arch or any(w <= 0 for w in self.ppo_net_arch):
            raise ConfigError(f"roboclip.ppo_net_arch must be positive layer widths, got {self.ppo_net_arch}")


@dataclass(frozen=True)
class FurlConfig:
    """FuRL (Fu et al.): fuzzy VLM rewards from projection heads aligned online, plus relay RL."""

    rho: float = 0.05
    """rho in the critic reward (success - 1) + rho * r_vlm, recomputed for every sampled batch."""
    task_reward: Literal["auto", "sparse", "env"] = "auto"
    """sparse: success - 1 (FuRL); env: r_task (the MVR paper's humanoid runs); auto: sparse if the task has success."""
    view: str = ""
    """Camera view to film (empty: the task's single view, cam_default for humanoid, corner2 for CW10)."""
    render_every: int = 9
    """Film one of every this many finished episodes (MVR's rendering schedule, as the MVR paper ran FuRL)."""
    frame_stride: int = 8
    """Steps between the filmed frames of an episode (8: MVR's frame budget)."""
    proj_hidden: int = 256
    """Hidden width of the two projection heads (FuRL: 256)."""
    proj_dim: int = 64
    """Output width of the projection heads (FuRL: 64)."""
    proj_lr: float = 1e-4
    """Adam learning rate of the projection heads (FuRL's)."""
    proj_batch_size: int = 256
    """Embeddings per projection-head step."""
    proj_steps: int = 0
    """Projection-head steps per rollout (0: one per agent gradient step, as FuRL's one per env step)."""
    margin: float = 0.1
    """Cosine margin of both alignment losses (FuRL's RewardModel default)."""
    l2_margin: float = 0.25
    """Before the first success: frame pairs whose goal distances differ by more than this are ordered."""
    gap: int = 10
    """Lag in steps between a positive embedding and its lagged positive (FuRL's gap)."""
    embed_buffer_size: int = 20_000
    """Capacity of each of the positive and negative embedding buffers (FuRL's)."""
    relay: bool = True
    """Relay RL: a task-reward SAC agent acts in alternating segments until relay_threshold positives."""
    relay_threshold: int = 2500
    """Positive embeddings (states of successful episodes up to their success) that end relay RL."""
    relay_segments: tuple[int, ...] = (50, 100, 150, 200)
    """Segment lengths drawn per episode for the alternation of the two agents (FuRL's relay_freqs)."""
    relay_noise: float = 0.2
    """Standard deviation of the Gaussian noise added to the relay agent's actions (FuRL's expl_noise)."""
    relay_lr: float = 1e-4
    """Learning rate of the relay SAC agent (FuRL's)."""
    relay_net_arch: tuple[int, ...] = (256, 256)
    """Hidden widths of the relay SAC agent (FuRL's)."""
    update_every: int = 100_000
    """Environment steps between refits of the state-to-embedding model (MVR's T_update)."""
    dataset_size: int = 20_000
    """Capacity of the (state, frozen image embedding) dataset in frames."""
    hidden: int = 512
    """Hidden width of the state-to-embedding model."""
    lr: float = 5e-4
    """AdamW learning rate of the state-to-embedding model."""
    weight_decay: float = 1e-3
    """AdamW weight decay of the state-to-embedding model."""
    batch_size: int = 256
    """Frames per gradient step of the state-to-embedding fit."""
    max_epochs: int = 50
    """Upper bound on passes over the dataset per refit."""
    patience: int = 5
    """Epochs without validation improvement before stopping."""
    val_fraction: float = 0.05
    """Held-out fraction of the filmed episodes for early stopping."""
    min_frames: int = 16
    """Frames the dataset must hold before the first fit."""

    def validate(self) -> None:
        _state_model_checks(self, "min_frames")
        _positive(self, "render_every", "frame_stride", "proj_hidden", "proj_dim", "proj_batch_size", "gap",
                  "embed_buffer_size", "relay_threshold")
        _in_range(self, "proj_lr", 0.0, 1.0, low_open=True)
        _in_range(self, "relay_lr", 0.0, 1.0, low_open=True)
        if self.proj_steps < 0:
            raise ConfigError(f"furl.proj_steps must be >= 0 (0: one per agent gradient step), got {self.proj_steps}")
        if not self.relay_segments or any(n <= 0 for n in self.relay_segments):
            raise ConfigError(f"furl.relay_segments must be positive step counts, got {self.relay_segments}")
        if not self.relay_net_arch or any(w <= 0 for w in self.relay_net_arch):
            raise ConfigError(f"furl.relay_net_arch must be positive layer widths, got {self.relay_net_arch}")


@dataclass(frozen=True)
class LogConfig:
    """Console and TensorBoard output."""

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
    """Reward method (``harness list methods``)."""
    variant: str | None = None
    """Named variant of the method (an ablation), stored in the run directory path."""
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
    mvr: MvrConfig = field(default_factory=MvrConfig)
    """MVR method settings."""
    vlm_rm: VlmRmConfig = field(default_factory=VlmRmConfig)
    """VLM-RM method settings."""
    roboclip: RoboclipConfig = field(default_factory=RoboclipConfig)
    """RoboCLIP method settings."""
    furl: FurlConfig = field(default_factory=FurlConfig)
    """FuRL method settings."""
    log: LogConfig = field(default_factory=LogConfig)
    """Logging."""

    def validate(self) -> None:
        if self.steps is not None and self.steps <= 0:
            raise ConfigError(f"steps must be a positive number of environment steps, got {self.steps}")
        if self.seed < 0:
            raise ConfigError(f"seed must be >= 0, got {self.seed}")
        for f in fields(self):
            value = getattr(self, f.name)
            if is_dataclass(value) and hasattr(value, "validate"):
                value.validate()
        if self.agent.train_every % self.env.n_envs:
            raise ConfigError(
                f"agent.train_every ({self.agent.train_every}) must be a multiple of env.n_envs ({self.env.n_envs})"
            )
        if self.variant is not None and ("/" in self.variant or not self.variant):
            raise ConfigError(f"variant must be a non-empty name without '/', got {self.variant!r}")


# Budget presets: applied after the defaults, before the file and --set overrides.
SMOKE_PRESET: dict[str, Any] = {
    "steps": 4_000,
    "agent.learning_starts": 1_000,
    "eval.every": 2_000,
    "eval.episodes": 2,
    "checkpoint.every": 2_000,
}


# ----------------------------------------------------------------------------------------------
# Field documentation, parsing and overrides
# ----------------------------------------------------------------------------------------------


@cache
def field_docs(cls: type) -> dict[str, str]:
    """The attribute docstrings of a dataclass (the string literal after each field)."""
    tree = ast.parse(inspect.getsource(cls))
    body = tree.body[0].body  # type: ignore[attr-defined]
    docs: dict[str, str] = {}
    for prev, node in zip(body, body[1:], strict=False):
        if (
            isinstance(prev, ast.AnnAssign)
            and isinstance(prev.target, ast.Name)
            and isinstance(node, ast.Expr)
            and isinstance(node.value, ast.Constant)
            and isinstance(node.value.value, str)
        ):
            docs[prev.target.id] = " ".join(node.value.value.split())
    return docs


@cache
def _hints(cls: type) -> dict[str, Any]:
    """Resolved field types of a config class (cached: validation asks for them on every field check)."""
    return typing.get_type_hints(cls)


def iter_keys(cls: type = RunConfig, prefix: str = "") -> list[tuple[str, Any, Any, str]]:
    """All dotted keys of a config class: (key, type, default, docstring)."""
    out = []
    default = cls()
    hints = _hints(cls)
    docs = field_docs(cls)
    for f in fields(cls):
        typ = hints[f.name]
        value = getattr(default, f.name)
        if is_dataclass(typ):
            out.extend(iter_keys(typ, prefix + f.name + "."))
        else:
            out.append((prefix + f.name, typ, value, docs.get(f.name, "")))
    return out


def describe_type(typ: Any) -> str:
    """Human text for a field type, used in error messages: 'one of tqc, sac', 'integer', ..."""
    origin = get_origin(typ)
    if origin is Literal:
        return "one of " + ", ".join(str(a) for a in get_args(typ))
    if origin in (typing.Union, types.UnionType):
        inner = [describe_type(a) for a in get_args(typ) if a is not type(None)]
        return " or ".join(inner) + " or none"
    if origin is tuple:
        if get_args(typ)[0] is str:
            return "comma-separated names, e.g. az000,az180"
        return "comma-separated integers, e.g. 256,256,256"
    return {int: "an integer", float: "a number", bool: "true or false", str: "a string"}.get(typ, str(typ))


def parse_value(key: str, typ: Any, raw: Any) -> Any:
    """Convert a CLI string (or a file value) to the field's type; fail naming the key and valid values."""
    origin = get_origin(typ)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in get_args(typ) if a is not type(None)]
        if raw is None or (isinstance(raw, str) and raw.lower() in ("none", "null", "")):
            return None
        return parse_value(key, args[0], raw)
    if origin is Literal:
        choices = get_args(typ)
        if raw not in choices:
            raise ConfigError(f"{key}={raw!r} is not valid; choose one of: {', '.join(map(str, choices))}")
        return raw
    if origin is tuple:
        try:
            items = raw if isinstance(raw, list | tuple) else [s for s in str(raw).replace(" ", "").split(",") if s]
            if get_args(typ)[0] is str:
                return tuple(str(x) for x in items)
            return tuple(int(x) for x in items)
        except (TypeError, ValueError):
            raise ConfigError(f"{key}={raw!r} is not valid; expected {describe_type(typ)}") from None
    try:
        if typ is bool:
            if isinstance(raw, bool):
                return raw
            low = str(raw).lower()
            if low in ("1", "true", "yes", "on"):
                return True
            if low in ("0", "false", "no", "off"):
                return False
            raise ValueError
        if typ is int:
            if isinstance(raw, bool):
                raise ValueError
            if isinstance(raw, str):
                as_float = float(raw.replace("_", ""))
                if as_float != int(as_float):
                    raise ValueError
                return int(as_float)
            if isinstance(raw, float) and raw != int(raw):
                raise ValueError
            return int(raw)
        if typ is float:
            if isinstance(raw, bool):
                raise ValueError
            return float(raw)
        if typ is str:
            return str(raw)
    except (TypeError, ValueError):
        raise ConfigError(f"{key}={raw!r} is not valid; expected {describe_type(typ)}") from None
    raise ConfigError(f"{key}: unsupported field type {typ}")


def _all_keys() -> dict[str, Any]:
    return {k: t for k, t, _, _ in iter_keys(RunConfig)}


def apply_overrides(cfg: RunConfig, overrides: dict[str, Any]) -> RunConfig:
    """Return a copy with dotted keys replaced; unknown keys fail listing close matches."""
    from difflib import get_close_matches

    known = _all_keys()
    for key, raw in overrides.items():
        if key not in known:
            near = get_close_matches(key, list(known), n=3)
            hint = f" Did you mean: {', '.join(near)}?" if near else " Run `harness config` to list every key."
            raise ConfigError(f"unknown config key {key!r}.{hint}")
        cfg = _replace_path(cfg, key.split("."), parse_value(key, known[key], raw))
    return cfg


def _replace_path(obj: Any, path: list[str], value: Any) -> Any:
    if len(path) == 1:
        return replace(obj, **{path[0]: value})
    return replace(obj, **{path[0]: _replace_path(getattr(obj, path[0]), path[1:], value)})


def parse_set_args(items: list[str]) -> dict[str, str]:
    """``["agent.batch_size=128", ...]`` -> ``{"agent.batch_size": "128"}``; malformed items fail."""
    out: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"--set expects key=value (e.g. agent.batch_size=128), got {item!r}")
        out[key.strip()] = value.strip()
    return out


def flatten(data: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested mapping -> dotted keys (for config files written as tables)."""
    out: dict[str, Any] = {}
    for k, v in data.items():
        key = prefix + k
        if isinstance(v, dict):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


def load_config_file(path: str | Path) -> dict[str, Any]:
    """Read a TOML or JSON config file (nested tables or dotted keys) into dotted overrides."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"config file {str(p)!r} does not exist")
    text = p.read_text()
    try:
        data = json.loads(text) if p.suffix == ".json" else tomllib.loads(text)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as err:
        kind = "JSON" if p.suffix == ".json" else "TOML"
        raise ConfigError(f"config file {str(p)!r} is not valid {kind}: {err}") from None
    return flatten(data)


def resolve_config(
    overrides: dict[str, Any] | None = None, config_file: str | Path | None = None, paper_budget: int | None = None
) -> RunConfig:
    """Defaults <- budget preset <- file <- overrides, validated. ``paper_budget`` fills ``steps``."""
    merged: dict[str, Any] = {}
    if config_file is not None:
        merged.update(load_config_file(config_file))
    merged.update(overrides or {})
    cfg = RunConfig()
    budget = merged.get("budget", cfg.budget)
    if budget not in BUDGETS:
        raise ConfigError(f"budget={budget!r} is not valid; choose one of: {', '.join(BUDGETS)}")
    if budget == "smoke":
        cfg = apply_overrides(cfg, SMOKE_PRESET)
    cfg = apply_overrides(cfg, merged)
    if "steps" in merged and merged["steps"] is not None and budget == "paper" and "budget" not in merged:
        cfg = replace(cfg, budget="custom")
    if cfg.steps is None:
        if cfg.budget == "custom":
            raise ConfigError("budget=custom needs steps (e.g. --steps 100000)")
        if paper_budget is not None:
            cfg = replace(cfg, steps=paper_budget)
    cfg.validate()
    return cfg


def to_dict(cfg: Any) -> dict[str, Any]:
    """JSON-ready nested dict (tuples become lists)."""
    return json.loads(json.dumps(dataclasses.asdict(cfg)))


def from_dict(data: dict[str, Any]) -> RunConfig:
    """Inverse of `to_dict`, validating every value (used when resuming from config.json)."""
    return apply_overrides(RunConfig(), {k: v for k, v in flatten(data).items()})


def _positive(obj: Any, *names: str) -> None:
    section = _section_name(obj)
    for n in names:
        v = getattr(obj, n)
        if v <= 0:
            raise ConfigError(f"{section}{n} must be a positive integer, got {v}")


def _in_range(obj: Any, name: str, lo: float, hi: float, low_open: bool = False) -> None:
    v = getattr(obj, name)
    ok = (lo < v if low_open else lo <= v) and v <= hi
    if not ok:
        bracket = "(" if low_open else "["
        raise ConfigError(f"{_section_name(obj)}{name} must be in {bracket}{lo}, {hi}], got {v}")


def _section_name(obj: Any) -> str:
    for f in fields(RunConfig):
        if isinstance(obj, _hints(RunConfig)[f.name]) if is_dataclass(_hints(RunConfig)[f.name]) else False:
            return f.name + "."
    return ""
