"""Simulation speed of the humanoid tasks: control steps/s without rendering and with one 224x224 view per step.

Each control step is 10 MuJoCo steps (50 Hz). Actions are uniform random, episodes reset when they end (the
reset cost is included), one process, one env. Prints a markdown table for benchmarks/RESULTS.md.

    MUJOCO_GL=osmesa .venv/bin/python benchmarks/humanoid_speed.py [--steps 3000] [--render-steps 300]
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

# Importing tasks first selects the GL backend (core.gl) before mujoco loads.
from tasks.humanoid.catalog import TASK_NAMES  # noqa: E402
from tasks.humanoid.env import H1Env  # noqa: E402


def steps_per_second(env: H1Env, steps: int, render: bool, seed: int = 0) -> tuple[float, int]:
    """Control steps per second over ``steps`` steps (after a short warm-up) and the number of resets."""
    actions = np.random.default_rng(seed).uniform(-1, 1, (steps, 19)).astype(np.float32)
    env.reset(seed=seed)
    for a in actions[:10]:  # warm-up: first renderer frame, caches
        env.step(a)
        if render:
            env.render()
    env.reset(seed=seed)
    resets = 0
    start = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if render:
            env.render()
        if terminated or truncated:
            env.reset()
            resets += 1
    return steps / (time.perf_counter() - start), resets


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    system = f"{platform.system()} {platform.release()}"
    return f"{cpu}, {os.cpu_count()} cores, {system}, Python {platform.python_version()}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000, help="control steps per task without rendering")
    parser.add_argument("--render-steps", type=int, default=300, help="control steps per task with rendering")
    parser.add_argument("--view", default="az180", help="rig view rendered each step")
    parser.add_argument("--tasks", nargs="*", default=list(TASK_NAMES), choices=TASK_NAMES)
    args = parser.parse_args()

    import mujoco

    print(f"date: {datetime.datetime.now().astimezone().isoformat(timespec='seconds')}")
    print(f"machine: {machine()}")
    print(f"mujoco {mujoco.__version__}, MUJOCO_GL={os.environ.get('MUJOCO_GL')}, view {args.view} 224x224 "
          f"('fast' preset: no shadows/reflections/multisampling)")
    print()
    print("| task | steps/s (no render) | steps/s (1 view 224x224) | resets (no render) |")
    print("|---|---:|---:|---:|")
    for task in args.tasks:
        env = H1Env(task, seed=0)
        plain, resets = steps_per_second(env, args.steps, render=False)
        env.close()
        env = H1Env(task, seed=0, render_mode="rgb_array", render_view=args.view)
        drawn, _ = steps_per_second(env, args.render_steps, render=True)
        env.close()
        print(f"| {task} | {plain:.0f} | {drawn:.0f} | {resets} |", flush=True)


if __name__ == "__main__":
    main()
