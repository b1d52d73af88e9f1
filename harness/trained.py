"""A trained run loaded for reading (``harness analyze``, ``inspect``): config, task, checkpoint, policy, method.

Nothing in the run directory is written or locked. The agent is rebuilt from the run's config (with a replay
buffer of a few transitions: its contents are not needed) and its parameters and the method's state are loaded
from a verified checkpoint, the newest intact one unless another is named. Rollouts follow the evaluation
protocol (`runtime.evaluation.rollouts`): the eval env seeded ``seed + eval.seed_offset``, restored to its
initial snapshot, the run's ``eval.deterministic`` policy; so the first ``eval.episodes`` rollouts are the
episodes of the run's evaluations.
"""

from __future__ import annotations

import zipfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import tasks as task_registry
from core.config import ConfigError
from methods.base import RewardMethod
from runtime.config import RunConfig, from_dict
from runtime.envs import TrackedEnv
from runtime.evaluation import Rollout, rollouts, success_bar
from runtime.observations import VisualEnv
from runtime.run_parts import build_run_parts
from runtime.runs import (
    CHECKPOINT_DIRS,
    CheckpointDamaged,
    RunDir,
    RunDirError,
    column_name,
    config_digest,
    read_json,
    select_checkpoint,
    verify_checkpoint,
)
from runtime.session_checkpoint import load_agent_and_method
from runtime.video import VideoScorer
from tasks.base import TaskSpec

Log = Callable[[str], Any]


@dataclass
class TrainedRun:
    """A run's config, task, policy and method as one checkpoint left them."""

    path: Path
    cfg: RunConfig
    task: TaskSpec
    method: RewardMethod
    agent: Any
    checkpoint: Path
    step: int
    """The env step the checkpoint was written at."""
    scorer: VideoScorer | None
    """The run's backbone behind a scorer (None: the method has no backbone)."""
    eval_env: TrackedEnv | VisualEnv
    """The run's evaluation env (with pixel observations: its visual layer around the `TrackedEnv`)."""
    eval_initial: dict[str, Any]
    model: Any
    """A copy of the task's MjModel as compiled (taken before any reset), for renderers; episodes bring scenes."""

    @property
    def label(self) -> str:
        """``suite/task method[/column] seed k``."""
        column = column_name(self.cfg.variant, self.cfg.label)
        return f"{self.task.key} {self.cfg.method}{'/' + column if column else ''} seed {self.cfg.seed}"

    @property
    def method_title(self) -> str:
        return self.cfg.method_info.title

    @property
    def success_bar(self) -> float | None:
        return success_bar(self.task)

    def rollouts(self, episodes: int) -> Iterator[Rollout]:
        """``episodes`` episodes of the run's evaluation protocol, with physics states when the env records them."""
        return rollouts(self.agent, self.eval_env, episodes, self.eval_initial, self.cfg.eval.deterministic)

    def close(self) -> None:
        self.eval_env.close()
        if (env := self.agent.get_env()) is not None:
            env.close()
        if self.scorer is not None:
            self.scorer.close()


def find_checkpoint(run: RunDir, digest: str, checkpoint: str | None, log: Log) -> tuple[Path, dict[str, Any]]:
    """The checkpoint to read: ``checkpoint`` (a folder name in the run, or a path), else the newest intact one."""
    if checkpoint is None:
        chosen = select_checkpoint(run, digest, log)
        if chosen is None:
            raise RunDirError(f"{run.path} has no checkpoint yet (no {CHECKPOINT_DIRS[0]}/): train it first")
        return chosen
    path = run.path / checkpoint if (run.path / checkpoint).is_dir() else Path(checkpoint)
    if not path.is_dir():
        raise RunDirError(f"--checkpoint {checkpoint}: no such checkpoint folder (in {run.path}: "
                          f"{', '.join(n for n in CHECKPOINT_DIRS if (run.path / n).is_dir()) or 'none'})")
    try:
        state = verify_checkpoint(path)
    except CheckpointDamaged as err:
        raise RunDirError(f"--checkpoint {checkpoint}: {err}") from None
    if state.get("config_digest") != digest:
        raise RunDirError(f"--checkpoint {checkpoint} was written by another config than {run.path}'s config.json")
    return path, state


def load_trained(path: Path, checkpoint: str | None = None, *, record_physics: bool | None = None,
                 require_backbone: bool = False, log: Log = print) -> TrainedRun:
    """Load run directory ``path`` at a checkpoint (see the module docstring); one-line RunDirErrors for bad input.

    ``record_physics``: whether rollouts carry physics states (default: when the method renders);
    ``require_backbone``: fail (before reading the checkpoint) when the method has no backbone."""
    path = Path(path)
    run = RunDir(path)
    if not path.is_dir():
        raise RunDirError(f"{path} does not exist")
    if not run.config_path.is_file():
        raise RunDirError(f"{path} is not a run directory (it has no config.json)")
    try:
        cfg = from_dict(read_json(run.config_path))
    except ConfigError as err:
        raise RunDirError(f"{run.config_path} does not load as a run config: {err}") from None
    task = task_registry.get_task(cfg.suite, cfg.task).configured(cfg.suite_config)
    if require_backbone and cfg.method_info.filming(cfg, task) is None:  # the declaration: nothing built yet
        raise RunDirError(f"{path}: method {cfg.method!r} has no backbone, so there is no VLM signal to analyze")
    ckpt, state = find_checkpoint(run, config_digest(cfg), checkpoint, log)  # bad input fails before any env exists
    parts = build_run_parts(cfg, task, loading=True, record_physics=record_physics)
    try:
        try:
            load_agent_and_method(parts.agent, parts.method, ckpt)
        except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile) as err:
            raise RunDirError(f"checkpoint {ckpt} does not load into the run's agent and method "
                              f"({type(err).__name__}: {err})") from None
    except BaseException:
        parts.close()
        raise
    return TrainedRun(path, cfg, task, parts.method, parts.agent, ckpt, int(state["step"]), parts.scorer,
                      parts.eval_env, parts.eval_initial, parts.model)
