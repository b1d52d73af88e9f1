"""The measured parts of benchmarks/gpu_check.py (TQC updates, rendering, ViCLIP-L encoding) with the sizes and time
limits of each mode; imported by it, each part run in a child process of its own."""

from __future__ import annotations

import os
import time
from typing import Any

import numpy as np

PAPER_MIN_PER_1M = 25.0
"""The paper's wall time of one 1M-step MetaWorld run (appendix: ~25 minutes on one RTX 4090)."""
ONE_MILLION = 1_000_000
PARTS = ("tqc", "render", "viclip", "run")

SIZES: dict[str, dict[str, Any]] = {
    "paper": {
        "tqc": {"net": 256, "layers": 3, "batch": 256, "gradient_steps": 16, "buffer": 200_000, "seconds": 15.0,
                "calls": 400},
        "render": {"size": 224, "frames": 400, "episode": 500},
        "viclip": {"batch": 32, "batches": 8, "config": {}},
        "run": {"steps": 20_000, "update_every": 15_000, "n_envs": 8, "eval_episodes": 10},
        "timeouts": {"tqc": 120, "render": 45, "viclip": 75, "run": 210},
    },
    "tiny": {
        "tqc": {"net": 16, "layers": 2, "batch": 32, "gradient_steps": 4, "buffer": 2_000, "seconds": 2.0,
                "calls": 20},
        "render": {"size": 64, "frames": 24, "episode": 40},
        "viclip": {"batch": 2, "batches": 2,
                   "config": {"image_size": 32, "patch_size": 16, "vision_width": 32, "vision_layers": 1,
                              "vision_heads": 2, "embed_dim": 16, "text_width": 32, "text_layers": 1,
                              "text_heads": 2}},
        "run": {"steps": 1_200, "update_every": 600, "n_envs": 2, "eval_episodes": 1},
        "timeouts": {"tqc": 120, "render": 60, "viclip": 60, "run": 240},
    },
}
"""Per mode: each part's sizes and its time limit in seconds (paper: 450 s at most, the two TQC arms 60 s each, so
the whole check stays under 8 minutes with the machine probe)."""


def now() -> float:
    """Seconds on the performance counter."""
    return time.perf_counter()


def _space_env(obs_dim: int, act_dim: int) -> Any:
    """A gymnasium env with window-close's spaces (39-d states, 4-d actions) that only exists to build an agent."""
    import gymnasium as gym

    class SpaceEnv(gym.Env):
        observation_space = gym.spaces.Box(-np.inf, np.inf, (obs_dim,), np.float32)
        action_space = gym.spaces.Box(-1.0, 1.0, (act_dim,), np.float32)

        def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
            return np.zeros(obs_dim, np.float32), {}

        def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
            return np.zeros(obs_dim, np.float32), 0.0, False, False, {}

    return SpaceEnv()


def part_tqc(sizes: dict[str, Any]) -> dict[str, Any]:
    """TQC gradient updates/s on JAX's default device: the agent as a run builds it, its buffer filled at random."""
    import jax
    from stable_baselines3.common.vec_env import DummyVecEnv

    from runtime.agents import build_agent
    from runtime.config import resolve_config

    s = sizes["tqc"]
    n_envs, obs_dim, act_dim = 8, 39, 4
    cfg = resolve_config({"agent.net_arch": ",".join([str(s["net"])] * s["layers"]), "agent.batch_size": s["batch"],
                          "agent.gradient_steps": s["gradient_steps"], "agent.buffer_size": s["buffer"],
                          "env.n_envs": n_envs}).agent
    env = DummyVecEnv([lambda: _space_env(obs_dim, act_dim) for _ in range(n_envs)])
    model = build_agent(cfg, env, seed=0, total_steps=ONE_MILLION, n_envs=n_envs)
    model.learn(total_timesteps=n_envs)  # sets up the loop (logger, progress) without training
    buf, rng = model.replay_buffer, np.random.default_rng(0)
    buf.observations[:] = rng.normal(size=buf.observations.shape)
    buf.next_observations[:] = rng.normal(size=buf.next_observations.shape)
    buf.actions[:] = rng.uniform(-1, 1, size=buf.actions.shape)
    buf.rewards[:] = rng.normal(size=buf.rewards.shape)
    buf.full, buf.pos = True, 0
    t0 = now()
    model.train(gradient_steps=s["gradient_steps"], batch_size=s["batch"])  # compiles
    jax.block_until_ready(model.key)
    compile_s = now() - t0
    calls, t0 = 0, now()
    while calls < s["calls"] and now() - t0 < s["seconds"]:
        model.train(gradient_steps=s["gradient_steps"], batch_size=s["batch"])
        calls += 1
    jax.block_until_ready(model.key)
    wall = now() - t0
    updates = calls * s["gradient_steps"]
    return {"backend": jax.default_backend(), "device": str(jax.devices()[0]), "updates": updates,
            "xla_flags": os.environ.get("XLA_FLAGS", ""),
            "seconds": wall, "updates_per_s": updates / wall, "compile_s": compile_s,
            "settings": {"net_arch": [s["net"]] * s["layers"], "batch_size": s["batch"], "n_quantiles": 50,
                         "gradient_steps_per_call": s["gradient_steps"], "buffer_transitions": s["buffer"]}}


def part_render(sizes: dict[str, Any]) -> dict[str, Any]:
    """ms/frame of the 4-view rig replaying a recorded window-close episode (the renderer MVR's scorer uses)."""
    import core  # noqa: F401  (GL backend before mujoco)
    import tasks
    from core.rendering import SceneRenderer, capture_state

    s = sizes["render"]
    task = tasks.get_task("cw10", "window-close")
    env = task.make_env(0)
    env.reset(seed=0)
    model, data = task.handles(env)
    rng = np.random.default_rng(0)
    states = [capture_state(model, data)]
    for _ in range(s["episode"] - 1):
        env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
        states.append(capture_state(model, data))
    rig = task.camera_rig
    views = (list(rig.default_views) or rig.names())[:4]
    t0 = now()
    renderer = SceneRenderer(model, rig, width=s["size"], height=s["size"])
    renderer.set_state(states[0])
    first = renderer.render(views[0])
    first_s = now() - t0
    t0 = now()
    for i in range(s["frames"]):
        renderer.set_state(states[i % len(states)])
        renderer.render(views[i % len(views)])
    wall = now() - t0
    renderer.close()
    env.close()
    return {"gl": os.environ.get("MUJOCO_GL", ""), "size": s["size"], "views": views, "frames": s["frames"],
            "ms_per_frame": 1e3 * wall / s["frames"], "frames_per_s": s["frames"] / wall,
            "first_frame_ms": 1e3 * first_s, "blank": bool(first.std() == 0)}


def viclip_backbone(device: str, tiny_config: dict[str, Any], batch_size: int) -> Any:
    """ViCLIP-L with random weights (at ``tiny_config``'s sizes when given) on ``device``."""
    from vlm.backbones import make_backbone
    from vlm.backbones.viclip import VICLIP_L, ViCLIPConfig

    config = ViCLIPConfig(**tiny_config) if tiny_config else VICLIP_L
    return make_backbone("viclip-l", device=device, batch_size=batch_size, random_weights=True, config=config)


def part_viclip(sizes: dict[str, Any], device: str) -> dict[str, Any]:
    """Clips/s of ViCLIP-L (random weights) on ``device``: fp16 autocast on CUDA, as runs encode."""
    import torch

    from vlm.backbones.viclip import random_clips

    s = sizes["viclip"]
    t0 = now()
    bb = viclip_backbone(device, s["config"], s["batch"])
    build_s = now() - t0
    clips = random_clips(s["batch"], bb.model.config)
    bb.encode_video(clips)  # warm-up: kernels, allocator
    t0 = now()
    for _ in range(s["batches"]):
        emb = bb.encode_video(clips)
    wall = now() - t0
    n = s["batches"] * s["batch"]
    return {"device": str(bb.device), "dtype": "float16 (autocast)" if bb.autocast else "float32",
            "parameters": sum(p.numel() for p in bb.model.parameters()), "batch": s["batch"], "clips": n,
            "clips_per_s": n / wall, "build_s": build_s, "embed_dim": int(emb.shape[1]),
            "torch": torch.__version__, "full_size": not s["config"]}


def cuda_available() -> bool:
    """torch sees a CUDA device."""
    import torch

    return bool(torch.cuda.is_available())
