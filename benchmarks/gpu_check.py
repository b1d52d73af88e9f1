"""The prepared GPU check: what the harness achieves on one GPU, in at most 8 minutes, as one JSON + Markdown summary.

    .venv/bin/python benchmarks/gpu_check.py [--out DIR]      # on a GPU machine (after make install ACCEL=cuda)
    .venv/bin/python benchmarks/gpu_check.py --cpu --tiny     # the same parts on the CPU at tiny sizes (CI, tests)

Parts, each in a child process of its own (a clean device, its own time limit; one that fails or overruns is
recorded as such and the others still run):
- ``tqc``: SBX TQC updates/s at the paper's settings (batch 256, [256]x3 actor and critics, 50 quantiles, 16
  gradient steps per call) from a filled replay buffer, on JAX's default device and on the CPU (JAX_PLATFORMS=cpu)
  in the same check.
- ``render``: MetaWorld window-close's 4-view rig replayed from a recorded episode at 224x224 (the paper's
  resolution), ms/frame, with the GL backend the harness picked (EGL on NVIDIA machines).
- ``viclip``: ViCLIP-L/14 clips/s with random weights, batch 32, fp16 autocast on CUDA (fp32 on the CPU).
- ``run``: an MVR run on cw10/window-close at the paper's settings with ViCLIP-L (random weights) for a fixed
  number of steps: env steps/s and the share of wall time in rendering, encoding, agent updates, reward-model fits
  and evaluation; then the projected wall time of a 1M-step run next to the paper's 25 min (RTX 4090).
The projection: learning_starts steps at the warm-up rate, the rest at the rate measured after the first update
(fits and evaluations excluded), plus 10 fits and 10 evaluations at their measured cost (1M / 10^5 each).
``--cpu`` keeps everything on the CPU; ``--tiny`` shrinks networks, batches, the model, the rig's resolution and
the run so the whole check takes about a minute (sizes are in the JSON). Numbers from ``--tiny`` are no benchmark.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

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


def _now() -> float:
    return time.perf_counter()


# ------------------------------------------------------------------------------------------------ the parts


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
    t0 = _now()
    model.train(gradient_steps=s["gradient_steps"], batch_size=s["batch"])  # compiles
    jax.block_until_ready(model.key)
    compile_s = _now() - t0
    calls, t0 = 0, _now()
    while calls < s["calls"] and _now() - t0 < s["seconds"]:
        model.train(gradient_steps=s["gradient_steps"], batch_size=s["batch"])
        calls += 1
    jax.block_until_ready(model.key)
    wall = _now() - t0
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
    t0 = _now()
    renderer = SceneRenderer(model, rig, width=s["size"], height=s["size"])
    renderer.set_state(states[0])
    first = renderer.render(views[0])
    first_s = _now() - t0
    t0 = _now()
    for i in range(s["frames"]):
        renderer.set_state(states[i % len(states)])
        renderer.render(views[i % len(views)])
    wall = _now() - t0
    renderer.close()
    env.close()
    return {"gl": os.environ.get("MUJOCO_GL", ""), "size": s["size"], "views": views, "frames": s["frames"],
            "ms_per_frame": 1e3 * wall / s["frames"], "frames_per_s": s["frames"] / wall,
            "first_frame_ms": 1e3 * first_s, "blank": bool(first.std() == 0)}


def _viclip(device: str, tiny_config: dict[str, Any], batch_size: int) -> Any:
    from vlm.backbones import make_backbone
    from vlm.backbones.viclip import VICLIP_L, ViCLIPConfig

    config = ViCLIPConfig(**tiny_config) if tiny_config else VICLIP_L
    return make_backbone("viclip-l", device=device, batch_size=batch_size, random_weights=True, config=config)


def part_viclip(sizes: dict[str, Any], device: str) -> dict[str, Any]:
    """Clips/s of ViCLIP-L (random weights) on ``device``: fp16 autocast on CUDA, as runs encode."""
    import torch

    from vlm.backbones.viclip import random_clips

    s = sizes["viclip"]
    t0 = _now()
    bb = _viclip(device, s["config"], s["batch"])
    build_s = _now() - t0
    clips = random_clips(s["batch"], bb.model.config)
    bb.encode_video(clips)  # warm-up: kernels, allocator
    t0 = _now()
    for _ in range(s["batches"]):
        emb = bb.encode_video(clips)
    wall = _now() - t0
    n = s["batches"] * s["batch"]
    return {"device": str(bb.device), "dtype": "float16 (autocast)" if bb.autocast else "float32",
            "parameters": sum(p.numel() for p in bb.model.parameters()), "batch": s["batch"], "clips": n,
            "clips_per_s": n / wall, "build_s": build_s, "embed_dim": int(emb.shape[1]),
            "torch": torch.__version__, "full_size": not s["config"]}


class _Timers:
    """Accumulated seconds per activity, filled by wrappers around the harness's own functions."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}
        self.calls: dict[str, int] = {}
        self.results: dict[str, int] = {}
        """Calls that returned something other than None (a fit that ran, not one skipped)."""
        self.marks: dict[str, float] = {}

    def add(self, name: str, seconds: float, result: Any = None) -> None:
        self.seconds[name] = self.seconds.get(name, 0.0) + seconds
        self.calls[name] = self.calls.get(name, 0) + 1
        self.results[name] = self.results.get(name, 0) + (result is not None)

    def wrap(self, name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        def timed(*args: Any, **kwargs: Any) -> Any:
            t0 = _now()
            out = fn(*args, **kwargs)
            self.add(name, _now() - t0, out)
            return out

        return timed


def part_run(sizes: dict[str, Any], device: str, tiny: bool, out: Path) -> dict[str, Any]:
    """An MVR run on window-close with ViCLIP-L (random weights) under ``out``, timed by activity."""
    import jax

    import runtime.session as session_mod
    import runtime.training as training
    import runtime.video as video
    from methods import METHODS
    from runtime.config import resolve_config

    s = sizes["run"]
    timers = _Timers()
    real_make = video.make_backbone

    def make_random_viclip(name: str, **kw: Any) -> Any:
        if name != "viclip-l":
            return real_make(name, **kw)
        bb = _viclip(kw.get("device", device), sizes["viclip"]["config"], kw.get("batch_size", 32))
        bb.encode_video = timers.wrap("encoding", bb.encode_video)
        return bb

    video.make_backbone = make_random_viclip
    video.render_segments = timers.wrap("rendering", video.render_segments)
    session_mod.evaluate = timers.wrap("evaluation", session_mod.evaluate)
    method_cls = METHODS.info("mvr").cls
    method_cls.update = timers.wrap("reward model (fits, relabeling)", method_cls.update)
    real_learn = session_mod.TrainingSession.learn

    def learn(session: Any) -> None:
        timers.marks["learn_start"] = _now()
        real_learn(session)

    session_mod.TrainingSession.learn = learn
    import sbx

    real_train = sbx.TQC.train

    def train_and_time(model: Any, *args: Any, **kwargs: Any) -> None:
        t0 = _now()
        real_train(model, *args, **kwargs)
        jax.block_until_ready(model.key)  # the update's own time, not the next step's
        if "first_update_start" not in timers.marks:  # the first call compiles: kept apart from the rates
            timers.marks.update(first_update_start=t0, first_update_end=_now(), first_update_step=model.num_timesteps)
            timers.add("agent update compile", _now() - t0)
        else:
            timers.add("agent updates", _now() - t0)

    sbx.TQC.train = train_and_time
    sets: dict[str, Any] = {
        "method": "mvr", "suite": "cw10", "task": "window-close", "seed": 0, "steps": s["steps"],
        "vlm.backbone": "viclip-l", "vlm.device": device, "mvr.device": device, "env.n_envs": s["n_envs"],
        "mvr.update_every": s["update_every"], "eval.every": s["steps"], "eval.episodes": s["eval_episodes"],
        "checkpoint.every": s["steps"], "log.progress": False, "log.tensorboard": False,
        "out": str(out),
    }
    if tiny:
        sets.update({"agent.net_arch": "16,16", "agent.batch_size": 32, "agent.buffer_size": 10_000,
                     "agent.learning_starts": 400, "render.width": 64, "render.height": 64, "mvr.render_every": 1,
                     "mvr.min_segments": 4, "mvr.hidden": 16, "mvr.embed_dim": 16, "mvr.max_epochs": 1})
    cfg = resolve_config(sets)
    t0 = _now()
    result = training.train(cfg, force=True, log=lambda *_: None)  # a rerun of the check starts the run over
    wall = _now() - t0
    marks = timers.marks
    timers.seconds["setup (envs, VLM, agent)"] = marks.get("learn_start", t0) - t0
    fits = timers.seconds.get("reward model (fits, relabeling)", 0.0)
    evals = timers.seconds.get("evaluation", 0.0)
    shares = {k: v / wall for k, v in timers.seconds.items()}
    shares["other (env steps, acting, buffer, callbacks)"] = max(0.0, 1.0 - sum(shares.values()))
    out: dict[str, Any] = {
        "steps": s["steps"], "wall_s": wall, "env_steps_per_s": s["steps"] / wall, "seconds": timers.seconds,
        "calls": timers.calls, "shares": shares, "learning_starts": cfg.agent.learning_starts, "n_envs": s["n_envs"],
        "render_size": cfg.render.width, "render_every": cfg.mvr.render_every, "update_every": cfg.mvr.update_every,
        "run_dir": str(result.path), "device": device,
    }
    if "first_update_start" in marks and "learn_start" in marks:
        first_step = int(marks["first_update_step"])
        warm_rate = first_step / max(1e-9, marks["first_update_start"] - marks["learn_start"])
        # after the first (compiling) update: fits and evaluations all fall in this window, taken out of the rate
        steady_s = max(1e-9, t0 + wall - marks["first_update_end"] - fits - evals)
        steady_rate = (s["steps"] - first_step) / steady_s
        from runtime.runs import RunDir

        rows = [r for r in RunDir(Path(result.path)).read_updates() if np.isfinite(r.get("fit_s", np.nan))]
        n_fits = len(rows)  # updates.csv: the fits that ran (an update with too few segments is skipped)
        fit_each = float(np.mean([r["fit_s"] + np.nan_to_num(r.get("relabel_s", 0.0)) for r in rows])) if rows else 0.0
        eval_each = evals / max(1, timers.calls.get("evaluation", 0)) if evals else 0.0
        paper_starts = 10_000  # the paper's learning starts; then T_update 1e5 (10 fits), an evaluation of 10
        eval_scale = 10 / max(1, s["eval_episodes"])  # episodes every 1e5 steps (10)
        projected = (paper_starts / warm_rate + (ONE_MILLION - paper_starts) / steady_rate
                     + ONE_MILLION // 100_000 * fit_each + 10 * eval_each * eval_scale)
        out["projection"] = {
            "warmup_steps_per_s": warm_rate, "learning_steps_per_s": steady_rate, "fits_measured": n_fits,
            "fit_s_each": fit_each, "evaluation_s_each": eval_each, "minutes_1M": projected / 60,
            "paper_minutes_1M": PAPER_MIN_PER_1M, "ratio_to_paper": projected / 60 / PAPER_MIN_PER_1M,
            "note": "10^4 warm-up steps at the warm-up rate, the rest at the rate after the first (compiling) update, "
                    "10 fits and 10 evaluations of 10 episodes at their measured cost, set-up and compilation left "
                    "out; a fit's cost grows with D (2x10^4 segments at most), so later fits cost more than this "
                    "run's first",
        }
    return out


def run_part(name: str, mode: str, cpu: bool, out: Path) -> dict[str, Any]:
    """One part in this process (the ``--part`` child); the run's directory goes under ``out/runs``."""
    sizes = SIZES[mode]
    device = "cpu" if cpu else "auto"
    if name == "tqc":
        return part_tqc(sizes)
    if name == "render":
        return part_render(sizes)
    if name == "viclip":
        return part_viclip(sizes, "cpu" if cpu else "cuda" if _cuda() else "cpu")
    if name == "run":
        return part_run(sizes, device, mode == "tiny", out / "runs")
    raise SystemExit(f"unknown part {name!r}; valid: {', '.join(PARTS)}")


def _cuda() -> bool:
    import torch

    return bool(torch.cuda.is_available())


# ------------------------------------------------------------------------------------------------ the check


def _child(name: str, mode: str, cpu: bool, platform_cpu: bool, timeout: float, out: Path) -> dict[str, Any]:
    """Run one part in a child process; its JSON result, or ``{"error": ...}`` (failure, overrun)."""
    env = dict(os.environ)
    if cpu or platform_cpu:
        env["JAX_PLATFORMS"] = "cpu"
    if cpu:
        env["CUDA_VISIBLE_DEVICES"] = ""
    cmd = [sys.executable, str(Path(__file__).resolve()), "--part", name, "--mode", mode, "--out", str(out)]
    cmd += ["--cpu"] if cpu else []
    t0 = _now()
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env, cwd=str(ROOT))
    except subprocess.TimeoutExpired:
        return {"error": f"over its {timeout:.0f} s limit", "process_s": _now() - t0}
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
    if proc.returncode != 0 or not lines:
        tail = [ln for ln in proc.stderr.strip().splitlines() if ln.strip()][-1:] or [f"exit {proc.returncode}"]
        return {"error": tail[0][:400], "process_s": _now() - t0}
    out = json.loads(lines[-1])
    out["process_s"] = _now() - t0
    return out


def machine() -> dict[str, Any]:
    """What the check ran on: host, CPUs, GPUs (nvidia-smi), library versions."""
    from harness.doctor import Facts, probe_jax, probe_machine, probe_torch

    f = Facts()
    probe_machine(f)
    probe_torch(f)
    probe_jax(f)
    return {"date": datetime.datetime.now().isoformat(timespec="seconds"), "host": platform.node(),
            "system": f.system, "python": f.python, "cpus": f.cpus, "affinity": len(f.affinity), "gpus": f.gpus,
            "torch": f.torch.version, "torch_cuda": f.torch.cuda_build, "cudnn": f.torch.cudnn,
            "jax": f.jax.version, "jax_backend": f.jax.backend, "jax_devices": f.jax.devices,
            "jax_cuda_plugin": f.jax.cuda_plugin, "mujoco_gl": os.environ.get("MUJOCO_GL", "")}


def _fmt(x: Any, spec: str = ".1f") -> str:
    return "n/a" if x is None else format(x, spec)


def markdown(summary: dict[str, Any]) -> str:
    """The summary as Markdown: one table per part, errors named."""
    m, p = summary["machine"], summary["parts"]
    lines = [f"# GPU check ({summary['mode']}{', CPU only' if summary['cpu'] else ''})", "",
             f"{m['date']} on {m['host']}: {m['system']}, {m['cpus']} CPUs, GPU: {'; '.join(m['gpus']) or 'none'}; "
             f"torch {m['torch']} (CUDA {m['torch_cuda'] or 'none'}), JAX {m['jax']} ({m['jax_backend']}), "
             f"MUJOCO_GL={m['mujoco_gl']}; total {summary['wall_s']:.0f} s.", ""]
    if summary["mode"] == "tiny":
        lines += ["Tiny sizes: a check that the script works, not a benchmark.", ""]

    def err(part: dict[str, Any] | None) -> str | None:
        return None if part is None else part.get("error")

    if "tqc_default" in p:
        lines += ["## TQC updates (SBX, paper settings)", "", "| device | updates/s | updates timed | compile s |",
                  "|---|---:|---:|---:|"]
        for key in ("tqc_default", "tqc_cpu"):
            part = p.get(key)
            if part is None:
                continue
            if err(part):
                lines.append(f"| {key} | failed: {err(part)} | | |")
            else:
                lines.append(f"| {part['device']} ({part['backend']}) | {part['updates_per_s']:.0f} | "
                             f"{part['updates']} | {part['compile_s']:.1f} |")
        if "tqc_speedup_default_over_cpu" in summary:
            speedup = summary["tqc_speedup_default_over_cpu"]
            lines += ["", f"Speed-up of JAX's default device over the CPU: x{speedup:.1f}"]
        lines.append("")
    if "render" in p:
        r = p["render"]
        lines += ["## Rendering (4-view rig, window-close)", ""]
        lines += [f"failed: {err(r)}"] if err(r) else [
            f"{r['gl']} at {r['size']}x{r['size']}: {r['ms_per_frame']:.2f} ms/frame ({r['frames_per_s']:.0f} "
            f"frames/s over {r['frames']} frames of {', '.join(r['views'])}); first frame with context "
            f"{r['first_frame_ms']:.0f} ms"]
        lines.append("")
    if "viclip" in p:
        v = p["viclip"]
        lines += ["## ViCLIP-L encoding (random weights)", ""]
        lines += [f"failed: {err(v)}"] if err(v) else [
            f"{v['device']}, {v['dtype']}, {v['parameters'] / 1e6:.0f}M parameters, batch {v['batch']}: "
            f"{v['clips_per_s']:.1f} clips/s"]
        lines.append("")
    if "run" in p:
        run = p["run"]
        lines += ["## MVR run (window-close, ViCLIP-L random weights)", ""]
        if err(run):
            lines.append(f"failed: {err(run)}")
        else:
            lines += [f"{run['steps']:,} steps in {run['wall_s']:.1f} s: {run['env_steps_per_s']:.0f} env steps/s "
                      f"({run['n_envs']} envs, learning starts {run['learning_starts']:,}, render 1 of every "
                      f"{run['render_every']} episodes at {run['render_size']}px, a fit every "
                      f"{run['update_every']:,} steps)", "", "| activity | share of wall time | s |",
                      "|---|---:|---:|"]
            for k, share in sorted(run["shares"].items(), key=lambda kv: -kv[1]):
                lines.append(f"| {k} | {100 * share:.1f}% | {_fmt(run['seconds'].get(k, share * run['wall_s']))} |")
            proj = run.get("projection")
            if proj:
                lines += ["", f"Projected 1M-step run: **{proj['minutes_1M']:.1f} min** (paper: "
                          f"{PAPER_MIN_PER_1M:.0f} min on one RTX 4090; x{proj['ratio_to_paper']:.2f}); warm-up "
                          f"{proj['warmup_steps_per_s']:.0f} steps/s, learning {proj['learning_steps_per_s']:.0f} "
                          f"steps/s, a fit {proj['fit_s_each']:.1f} s, an evaluation {proj['evaluation_s_each']:.1f} "
                          f"s. {proj['note']}."]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--cpu", action="store_true", help="everything on the CPU (no GPU needed)")
    p.add_argument("--tiny", action="store_true", help="tiny sizes: checks the script, measures nothing useful")
    p.add_argument("--out", default="runs/gpu_check", help="folder of gpu_check.json, gpu_check.md and the run")
    p.add_argument("--parts", nargs="+", choices=PARTS, default=list(PARTS), help="run only these parts")
    p.add_argument("--part", choices=PARTS, help=argparse.SUPPRESS)  # a child: one part, JSON on stdout
    p.add_argument("--mode", choices=tuple(SIZES), default="paper", help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a.part:
        print(json.dumps(run_part(a.part, a.mode, a.cpu, Path(a.out).resolve())), flush=True)
        return 0
    mode = "tiny" if a.tiny else "paper"
    limits = SIZES[mode]["timeouts"]
    out = Path(a.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    t0 = _now()
    parts: dict[str, Any] = {}
    for name in a.parts:
        print(f"[gpu_check] {name} ...", file=sys.stderr, flush=True)
        if name == "tqc":
            parts["tqc_default"] = _child("tqc", mode, a.cpu, False, limits["tqc"] / (1 if a.cpu else 2), out)
            if not a.cpu:  # the same updates on the CPU, for the GPU's speed-up
                parts["tqc_cpu"] = _child("tqc", mode, False, True, limits["tqc"] / 2, out)
        else:
            parts[name] = _child(name, mode, a.cpu, False, limits[name], out)
        for key, value in parts.items():
            if key.startswith(name) and "error" in value:
                print(f"[gpu_check] {key} failed: {value['error']}", file=sys.stderr, flush=True)
    tq, tc = parts.get("tqc_default", {}), parts.get("tqc_cpu", {})
    summary = {"mode": mode, "cpu": a.cpu, "machine": machine(), "parts": parts, "wall_s": _now() - t0,
               "sizes": {k: v for k, v in SIZES[mode].items() if k != "timeouts"}}
    if "updates_per_s" in tq and "updates_per_s" in tc:
        summary["tqc_speedup_default_over_cpu"] = tq["updates_per_s"] / tc["updates_per_s"]
    (out / "gpu_check.json").write_text(json.dumps(summary, indent=2) + "\n")
    (out / "gpu_check.md").write_text(markdown(summary))
    print(markdown(summary))
    print(f"[gpu_check] wrote {out / 'gpu_check.json'} and {out / 'gpu_check.md'} in {summary['wall_s']:.0f} s",
          file=sys.stderr)
    failed = [k for k, v in parts.items() if "error" in v]
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
