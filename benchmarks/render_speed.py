"""Rendered frames/s of SceneRenderer's "fast" and "default" visual presets on MetaWorld window-close (224 x 224).

A 500-step episode of random actions is recorded once (physics states via capture_state); each preset then
replays recorded states and renders them, cycling through the four MVR azimuth views, in a renderer of its
own (a fresh env per preset, since the "fast" preset edits the model's visual settings). Two numbers per
preset: plain frames/s (set_state + render), and the segment pipeline of `runtime.segments` (8 frames of
each 64-step segment, one view: what ViCLIP consumes per episode). Prints a markdown table.

    MUJOCO_GL=osmesa .venv/bin/python benchmarks/render_speed.py [--frames 200] [--size 224]
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import core  # noqa: E402,F401  (GL backend before mujoco)
from core.rendering import CameraRig, SceneRenderer, azimuth_views, capture_scene, capture_state  # noqa: E402
from runtime.segments import render_segments  # noqa: E402


def make_env() -> tuple[Any, CameraRig, Any]:
    """(env, rig, handles) of window-close: the project's task if registered, else MetaWorld directly."""
    try:
        import tasks

        task = tasks.get_task("cw10", "window-close")
        return task.make_env(0), task.camera_rig, task.handles
    except Exception:  # the cw10 suite not registered yet
        import gymnasium as gym
        import metaworld  # noqa: F401

        env = gym.make("Meta-World/MT1", env_name="window-close-v3", seed=0, disable_env_checker=True)
        rig = CameraRig(azimuth_views((0, 90, 180, 270), distance=2.0, elevation=-20.0, lookat=(0.0, 0.5, 0.0)))
        return env, rig, lambda e: (e.unwrapped.model, e.unwrapped.data)


def record_episode(steps: int = 500) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """(physics states, scene) of one random-action episode."""
    env, _, handles = make_env()
    env.reset()
    model, data = handles(env)
    scene = capture_scene(model)
    rng = np.random.default_rng(0)
    states = [capture_state(model, data)]
    for _ in range(steps - 1):
        env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
        states.append(capture_state(model, data))
    env.close()
    return np.stack(states), scene


def bench(preset: str, states: np.ndarray, scene: dict[str, np.ndarray], n_frames: int, size: int,
          ) -> tuple[float, float]:
    env, rig, handles = make_env()
    model, _ = handles(env)
    renderer = SceneRenderer(model, rig, width=size, height=size, visual=preset)
    views = ["az000", "az090", "az180", "az270"]
    renderer.set_scene(scene)
    renderer.set_state(states[0])
    renderer.render(views[0])  # warm-up: GL context, textures
    start = time.perf_counter()
    for i in range(n_frames):
        renderer.set_state(states[i % len(states)])
        renderer.render(views[i % 4])
    fps = n_frames / (time.perf_counter() - start)
    start = time.perf_counter()
    out = render_segments(renderer, states, "az090", scene=scene, length=64, stride=64, n_frames=8)["az090"]
    seg_s = time.perf_counter() - start
    renderer.close()
    env.close()
    return fps, out.rendered_steps.size / seg_s


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=200, help="frames timed per preset (fast); default preset: / 4")
    p.add_argument("--size", type=int, default=224)
    args = p.parse_args()
    states, scene = record_episode()
    print(f"date: {datetime.date.today()}  machine: {platform.machine()} {os.cpu_count()} cores, "
          f"MUJOCO_GL={os.environ.get('MUJOCO_GL')}, {args.size}x{args.size}")
    print("\n| preset | frames timed | frames/s (replay + render) | segment pipeline frames/s (56 of 500 steps) |")
    print("|---|---|---|---|")
    for preset in ("fast", "default"):
        n = args.frames if preset == "fast" else max(20, args.frames // 4)
        fps, seg_fps = bench(preset, states, scene, n, args.size)
        print(f"| {preset} | {n} | {fps:.1f} | {seg_fps:.1f} |", flush=True)


if __name__ == "__main__":
    main()
