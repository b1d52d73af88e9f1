"""Optional Weights & Biases logging (``log.wandb``): one W&B run per run directory, fed by the agent's SB3 logger.

`WandbWriter` is an SB3 logger writer beside TensorBoard's: every dump (the ``log.every`` scalars of
`runtime.scalars`, the evaluation rows as ``eval/*``, the method's updates as ``method/*``) becomes one
``run.log(..., step=<environment step>)``. wandb is imported only when ``log.wandb`` is on, never at module import.

The W&B run id is ``<run id>-<tag>``: the run's id (`config_digest`'s first 10 hex digits, ``harness sweep``'s
``run_id``) and 6 hex digits of the run directory's absolute path and creation time (meta.json's ``created``, kept
across resumes). A resume of the directory continues the same W&B run (``resume="allow"``); a start over (--force)
or the same config in another ``--out`` is a new W&B run instead of appending to a finished one.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from stable_baselines3.common.logger import KVWriter, filter_excluded_keys

from core.config import ConfigError
from core.run_format import META_FILE
from runtime.config import to_dict
from runtime.runs import column_name, config_digest, read_json

if TYPE_CHECKING:
    from runtime.config import LogConfig, RunConfig
    from tasks.base import TaskSpec

WANDB_PIP = "pip install 'mvr-harness[wandb]'"
"""What installs wandb for the harness (the ``wandb`` extra of pyproject.toml)."""


def wandb_wanted(log: LogConfig) -> bool:
    """Whether a run logs to W&B: ``log.wandb`` on and ``log.wandb_mode`` not ``disabled``."""
    return bool(log.wandb) and log.wandb_mode != "disabled"


def require_wandb(log: LogConfig) -> None:
    """A one-line ConfigError, before anything is built, when the run logs to W&B and wandb is not installed."""
    if not wandb_wanted(log):
        return
    try:
        import wandb  # noqa: F401
    except ImportError:
        raise ConfigError(f"log.wandb=true needs the wandb package, which is not installed: {WANDB_PIP} "
                          "(or set log.wandb=false)") from None


def wandb_run_id(cfg: RunConfig, run_path: Path) -> str:
    """``<run id>-<tag>``: stable over the resumes of one run directory, new for a start over or another --out."""
    meta_path = run_path / META_FILE
    created = read_json(meta_path).get("created", "") if meta_path.is_file() else ""
    tag = hashlib.sha256(f"{run_path.resolve()}|{created}".encode()).hexdigest()[:6]
    return f"{config_digest(cfg)[:10]}-{tag}"


def wandb_name(cfg: RunConfig, task: TaskSpec) -> str:
    """The W&B display name: ``<suite>/<task> <method>[/<variant>[+<label>]] s<seed>``."""
    column = column_name(cfg.variant, cfg.label)
    return f"{task.key} {cfg.method}{f'/{column}' if column else ''} s{cfg.seed}"


def wandb_config(cfg: RunConfig, run_path: Path) -> dict[str, Any]:
    """The resolved config (config.json's dict) and a ``harness`` entry: run id, directory, git commit."""
    meta_path = run_path / META_FILE
    meta = read_json(meta_path) if meta_path.is_file() else {}
    return {**to_dict(cfg), "harness": {"run_id": config_digest(cfg)[:10], "run_dir": str(run_path.resolve()),
                                        "git_commit": meta.get("git_commit"), "git_dirty": meta.get("git_dirty")}}


def _number(value: Any) -> float | int | None:
    """A loggable number (Python or numpy, not bool), else None (text, videos and figures stay TensorBoard's)."""
    if isinstance(value, bool | np.bool_):
        return None
    if isinstance(value, np.generic):
        value = value.item()
    return value if isinstance(value, int | float) else None


class WandbWriter(KVWriter):
    """Sends each SB3 logger dump to a W&B run at the dump's environment step.

    A resumed online run's history already reaches the step where the killed session stopped: steps below the
    run's next step (``run.step`` at start; 0 offline) are skipped instead of refused with a warning each (an exact
    resume logs the same values there)."""

    def __init__(self, run: Any) -> None:
        self.run = run
        self.first_step = int(run.step)

    def write(self, key_values: dict[str, Any], key_excluded: dict[str, tuple[str, ...]], step: int = 0) -> None:
        if self.run is None or step < self.first_step:
            return
        data = {k: n for k, v in filter_excluded_keys(key_values, key_excluded, "wandb").items()
                if (n := _number(v)) is not None}
        if data:
            self.run.log(data, step=int(step))

    def close(self) -> None:
        """Finish the W&B run (once)."""
        if self.run is not None:
            run, self.run = self.run, None
            run.finish()


def start_wandb(cfg: RunConfig, task: TaskSpec, run_path: Path) -> WandbWriter:
    """Start (or resume) the run's W&B run under ``<run>/wandb``; a W&B failure (online without a login) is a
    one-line ConfigError before training starts."""
    import wandb

    log = cfg.log
    try:
        run = wandb.init(project=log.wandb_project, entity=log.wandb_entity or None, group=log.wandb_group or None,
                         name=wandb_name(cfg, task), id=wandb_run_id(cfg, run_path), resume="allow",
                         dir=str(run_path), mode=log.wandb_mode, config=wandb_config(cfg, run_path),
                         reinit="finish_previous",  # a run of this process not finished yet (its session died)
                         settings=wandb.Settings(console="off", disable_git=True))
    except wandb.errors.Error as err:
        raise ConfigError(f"log.wandb: W&B could not start a run in {log.wandb_mode} mode ({err}); run `wandb login`, "
                          "or set log.wandb_mode=offline and `wandb sync` later") from None
    return WandbWriter(run)
