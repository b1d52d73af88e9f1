"""The ten CW10 tasks: seeded envs, the paper's prompts, the camera rig and the success metric."""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version
from typing import Any

from core.rendering import CameraRig, CameraSpec, azimuth_views
from tasks.base import TaskSpec
from tasks.metaworld.progress import task_progress

# Appendix table "Text instructions for MetaWorld robot tasks", in CW10 order.
CW10_PROMPTS: dict[str, str] = {
    "hammer": "a robot gripper hammering a screw on the wall",
    "push-wall": "a robot gripper bypassing a wall and pushing a cylinder",
    "faucet-close": "a robot gripper rotating the faucet clockwise",
    "push-back": "a robot gripper pushing the wooden block backward",
    "stick-pull": "a robot gripper pulling a stick",
    "handle-press-side": "a robot gripper pressing a handle down sideways",
    "push": "a robot gripper pushing a cylinder",
    "shelf-place": "a robot gripper picking and placing a cube onto a shelf",
    "window-close": "a robot gripper pushing and closing a window",
    "peg-unplug-side": "a robot gripper unplugging a peg sideways",
}

EPISODE_STEPS = 500
PAPER_BUDGET = 1_000_000

# Four free cameras around the workspace (the MVR code's: distance 2, elevation -20, lookat (0, 0.5, 0)),
# MetaWorld's named cameras (corner cameras are mounted upside down), and the gripper camera.
CW10_RIG = CameraRig(
    views=azimuth_views((0, 90, 180, 270), distance=2.0, elevation=-20.0, lookat=(0.0, 0.5, 0.0))
    + tuple(
        CameraSpec(name=c, kind="fixed", camera=c, rotate_180=True) for c in ("corner", "corner2", "corner3", "corner4")
    )
    + (
        CameraSpec(name="topview", kind="fixed", camera="topview"),
        CameraSpec(name="behindGripper", kind="fixed", camera="behindGripper"),
        CameraSpec(name="gripperPOV", kind="fixed", camera="gripperPOV"),
    ),
    default_views=("az000", "az090", "az180", "az270"),
    extra={"hand": "gripperPOV", "obs": "corner2"},
)
"""``obs``: the default view of pixel observations (``obs.visual``): ``corner2``, the MetaWorld camera pixel-based
agents commonly use (TD-MPC's and DrQ-v2's MetaWorld wrappers); the MVR paper does not name its view."""


def _metaworld_version() -> str:
    try:
        return version("metaworld")
    except PackageNotFoundError:  # pragma: no cover
        return "unknown"


def make_cw10_env(task: str, seed: int, render: bool = False) -> Any:
    """A seeded MT1 env for ``task`` (random goal per reset), 500-step episodes, no early termination.

    The MT1 wrapper ignores ``reset(seed=...)``: its goal sampler and the env are seeded here, once.
    Episodes are not terminated on success (the paper reports success at the final step).
    """
    import gymnasium as gym
    import metaworld  # noqa: F401  (registers Meta-World/MT1)

    if task not in CW10_PROMPTS:
        raise KeyError(f"unknown cw10 task {task!r}; valid: {', '.join(CW10_PROMPTS)}")
    kwargs: dict[str, Any] = {"env_name": f"{task}-v3", "seed": int(seed), "disable_env_checker": True}
    if render:
        kwargs.update(render_mode="rgb_array", width=224, height=224)
    env = gym.make("Meta-World/MT1", **kwargs)
    w = env
    while hasattr(w, "env"):
        if hasattr(w, "toggle_terminate_on_success"):
            w.toggle_terminate_on_success(False)
        w = w.env
    return env


NAME = "cw10"


DESCRIPTION = "MetaWorld CW10 (Continual World's 10 tasks), metaworld 3.x -v3, success"


def suite_specs() -> list[TaskSpec]:
    """The suite's ten TaskSpecs in CW10 order; no env is built here."""
    from functools import partial

    env_version = f"metaworld {_metaworld_version()} (v3 envs, reward v2, MT1 random goals, 500 steps)"
    specs = []
    for order, (name, prompt) in enumerate(CW10_PROMPTS.items()):
        specs.append(
            TaskSpec(
                suite=NAME,
                name=name,
                make_env=partial(make_cw10_env, name),
                prompt=prompt,
                camera_rig=CW10_RIG,
                metric="success",
                episode_steps=EPISODE_STEPS,
                paper_budget=PAPER_BUDGET,
                obs_dim=39,
                action_dim=4,
                success_bar=None,
                max_return=None,
                description=f"MetaWorld {name}-v3: {prompt}",
                env_version=env_version,
                progress=task_progress(name),
                extra={"env_id": f"{name}-v3"},
                domain="metaworld",
                order=order,
            )
        )
    return specs
