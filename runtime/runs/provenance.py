"""meta.json: the provenance of a run start (commit, versions, machine, command) and the task and method facts
reports read."""

from __future__ import annotations

import os
import platform
import socket
import subprocess
import sys
import time
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import TYPE_CHECKING, Any

from core.run_format import META_SCHEMA
from runtime.runs.names import column_name

if TYPE_CHECKING:
    from runtime.config import RunConfig
    from tasks.base import TaskSpec

VERSIONED_PACKAGES = (
    "mujoco", "metaworld", "gymnasium", "jax", "jaxlib", "flax", "sbx-rl", "stable-baselines3", "sb3-contrib",
    "torch", "numpy", "dm-control",
)


def package_versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for name in VERSIONED_PACKAGES:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "not installed"
    return out


def git_commit() -> dict[str, Any]:
    """Commit and dirty flag of the harness source tree (None outside a git checkout)."""
    root = Path(__file__).resolve().parents[2]
    try:
        commit = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                                timeout=10, check=True).stdout.strip()
        dirty = bool(subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                                    capture_output=True, text=True, timeout=10).stdout.strip())
        return {"commit": commit, "dirty": dirty}
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}


def _suite_tasks(task: TaskSpec) -> list[str]:
    """The names of the task's suite in report-table order (just the task when its suite is not registered)."""
    from tasks import TASKS

    specs = [s for s in (TASKS.get(k) for k in TASKS.names()) if s.suite == task.suite]
    names = [s.name for s in sorted(specs, key=lambda s: (s.order, s.name))]
    return names if task.name in names else [*names, task.name]


def task_meta(task: TaskSpec) -> dict[str, Any]:
    """meta.json's ``task`` entry: every fact about the task that reports need, so reports never import tasks."""
    return {
        "suite": task.suite,
        "name": task.name,
        "key": task.key,
        "title": task.title or task.name,
        "domain": task.domain or task.suite,
        "group": task.group or None,
        "order": task.order,
        "suite_tasks": _suite_tasks(task),
        "metric": task.metric,
        "max_return": task.max_return,
        "success_bar": task.success_bar,
        "paper_budget": task.paper_budget,
        "episode_steps": task.episode_steps,
        "obs_dim": task.obs_dim,
        "action_dim": task.action_dim,
        "env_version": task.env_version,
        "description": task.description,
    }


def method_meta(method: str, variant: str | None, label: str | None) -> dict[str, Any]:
    """meta.json's ``method`` entry: the method's report title and column order (its registration order), the
    method's variant, the sweep label and the column (= directory) name they make."""
    from methods import METHODS

    info = METHODS.info(method)
    return {
        "name": method,
        "title": info.title,
        "order": info.order,
        "variant": variant,
        "label": label,
        "column": column_name(variant, label),
    }


def _cpu_affinity() -> list[int] | None:
    try:
        return sorted(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # not on every platform
        return None


def run_meta(cfg: RunConfig, task: TaskSpec) -> dict[str, Any]:
    """The provenance of one run start: commit, versions, machine, command, and the task and method entries."""
    commit = git_commit()
    return {
        "schema": META_SCHEMA,
        "git_commit": commit["commit"],
        "git_dirty": commit["dirty"],
        "versions": package_versions(),
        "env_version": task.env_version,
        "task": task_meta(task),
        "method": method_meta(cfg.method, cfg.variant, cfg.label),
        "gl_backend": os.environ.get("MUJOCO_GL"),
        "machine": {
            "hostname": socket.gethostname(),
            "platform": platform.platform(),
            "processor": platform.machine(),
            "cpus": os.cpu_count(),
            "cpu_affinity": _cpu_affinity(),
        },
        "command": sys.argv,
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
