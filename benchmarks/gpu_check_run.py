"""The ``run`` part of benchmarks/gpu_check.py: an MVR run on window-close with ViCLIP-L (random weights), its wall
time split by activity (`Timers` wrapped around the harness's own functions) and projected to a 1M-step run."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.gpu_check_parts import ONE_MILLION, PAPER_MIN_PER_1M, now, viclip_backbone


class Timers:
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
            t0 = now()
            out = fn(*args, **kwargs)
            self.add(name, now() - t0, out)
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
    timers = Timers()
    real_make = video.make_backbone

    def make_random_viclip(name: str, **kw: Any) -> Any:
        if name != "viclip-l":
            return real_make(name, **kw)
        bb = viclip_backbone(kw.get("device", device), sizes["viclip"]["config"], kw.get("batch_size", 32))
        bb.encode_video = timers.wrap("encoding", bb.encode_video)
        return bb

    video.make_backbone = make_random_viclip
    video.render_segments = timers.wrap("rendering", video.render_segments)
    session_mod.evaluate = timers.wrap("evaluation", session_mod.evaluate)
    method_cls = METHODS.info("mvr").cls
    method_cls.update = timers.wrap("reward model (fits, relabeling)", method_cls.update)
    real_learn = session_mod.TrainingSession.learn

    def learn(session: Any) -> None:
        timers.marks["learn_start"] = now()
        real_learn(session)

    session_mod.TrainingSession.learn = learn
    import sbx

    real_train = sbx.TQC.train

    def train_and_time(model: Any, *args: Any, **kwargs: Any) -> None:
        t0 = now()
        real_train(model, *args, **kwargs)
        jax.block_until_ready(model.key)  # the update's own time, not the next step's
        if "first_update_start" not in timers.marks:  # the first call compiles: kept apart from the rates
            timers.marks.update(first_update_start=t0, first_update_end=now(), first_update_step=model.num_timesteps)
            timers.add("agent update compile", now() - t0)
        else:
            timers.add("agent updates", now() - t0)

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
    t0 = now()
    result = training.train(cfg, force=True, log=lambda *_: None)  # a rerun of the check starts the run over
    wall = now() - t0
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
