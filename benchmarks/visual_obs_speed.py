"""Env steps/s of the training vector env with and without visual observations (``obs.visual``), on CPU.

The harness's own pieces: `runtime.run_parts.make_env_fn` envs in a DummyVecEnv (``--envs``, default 8 as the
paper's runs), plain or wrapped by `runtime.observations.VisualVecEnv` (one view rendered per env per step, all
frames encoded in one batch); uniform random actions (MetaWorld episodes last 500 steps, so a short run has no
reset: an ended episode adds one frame, encoded in a batch of its own).
Encoders: ``none`` (state observations), ``test`` (fixed random projection) and ``r3m-18`` with random weights
(R3M's architecture and preprocessing; speed does not depend on the weights). Per encoder: env steps/s
(transitions of all envs), and the split of each vector step into rendering (everything but the encoder) and
encoding. Prints a markdown table.

    MUJOCO_GL=osmesa .venv/bin/python benchmarks/visual_obs_speed.py [--steps 25] [--envs 8] [--size 224]
        [--encoders none,test,r3m-18] [--task cw10/window-close]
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


def bench(encoder_name: str, task: Any, n_envs: int, steps: int, size: int) -> dict[str, float]:
    """Time ``steps`` vector-env steps (after one warm-up step) with ``encoder_name`` ('none': no wrapper)."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    from runtime.config import ObsConfig
    from runtime.observations import VisualObservations
    from runtime.run_parts import make_env_fn
    from vlm.encoders import make_encoder

    visual = None
    spent = {"encode": 0.0}
    if encoder_name != "none":
        encoder = make_encoder(encoder_name, device="cpu", random_weights=True)
        encode = encoder.encode

        def timed(frames: np.ndarray) -> np.ndarray:
            t0 = time.perf_counter()
            out = encode(frames)
            spent["encode"] += time.perf_counter() - t0
            return out

        encoder.encode = timed  # type: ignore[method-assign]
        visual = VisualObservations(ObsConfig(visual=encoder_name, width=size, height=size), task, encoder=encoder)
    vec = DummyVecEnv([make_env_fn(task, rank, False, False, visual) for rank in range(n_envs)])
    env = vec if visual is None else visual.vec_env(vec)
    rng = np.random.default_rng(0)
    env.reset()
    env.step(rng.uniform(-1, 1, (n_envs, task.action_dim)).astype(np.float32))  # warm-up: GL contexts, kernels
    spent["encode"] = 0.0
    t0 = time.perf_counter()
    for _ in range(steps):
        env.step(rng.uniform(-1, 1, (n_envs, task.action_dim)).astype(np.float32))
    wall = time.perf_counter() - t0
    env.close()
    per_step = wall / steps
    return {"steps_per_s": steps * n_envs / wall, "ms_per_vec_step": 1e3 * per_step,
            "encode_ms": 1e3 * spent["encode"] / steps, "rest_ms": 1e3 * (wall - spent["encode"]) / steps}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=25, help="timed vector-env steps per encoder")
    ap.add_argument("--envs", type=int, default=8)
    ap.add_argument("--size", type=int, default=224, help="rendered frame size (square)")
    ap.add_argument("--encoders", default="none,test,r3m-18")
    ap.add_argument("--task", default="cw10/window-close")
    args = ap.parse_args()

    import torch

    import tasks

    task = tasks.get_task(*args.task.split("/"))
    print(f"# visual observations: {args.task}, {args.envs} envs, {args.steps} timed vector steps, "
          f"{args.size}x{args.size} view {task.camera_rig.observation_view()}")
    print(f"{datetime.date.today()}  {platform.processor() or platform.machine()}  {os.cpu_count()} cpus  "
          f"load {os.getloadavg()[0]:.1f}  MUJOCO_GL={os.environ.get('MUJOCO_GL')}  torch {torch.__version__} "
          f"({torch.get_num_threads()} threads)")
    print()
    print("| observation | env steps/s | ms per vector step | of which encoding | rendering + env |")
    print("|---|---:|---:|---:|---:|")
    for name in args.encoders.split(","):
        r = bench(name, task, args.envs, args.steps, args.size)
        label = "state only" if name == "none" else f"state + {name}"
        print(f"| {label} | {r['steps_per_s']:.1f} | {r['ms_per_vec_step']:.1f} | {r['encode_ms']:.1f} | "
              f"{r['rest_ms']:.1f} |", flush=True)
    print(f"\nload average at the end: {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
