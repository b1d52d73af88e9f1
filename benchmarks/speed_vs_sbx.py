"""Env-steps/s of `harness run` (task-only TQC) against a bare `sbx.TQC.learn()` with the same hyperparameters.

Both train on the same CW10 task with the paper's agent settings (8 envs, batch 256, 16 gradient steps
every 16 transitions, [256]*3 nets, 50 quantiles, gSDE) for ``--steps`` steps; arms alternate
(bare, harness, bare, harness, ...) so machine load affects both alike. The harness arm's own
evaluation and final checkpoint are timed separately: the overhead that counts is the training loop's.

    python benchmarks/speed_vs_sbx.py --task window-close --steps 6000 --learning-starts 1000 --repeats 2
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time

os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1")


def bare_sbx(task: str, steps: int, learning_starts: int, seed: int = 0) -> float:
    import sbx
    from stable_baselines3.common.vec_env import DummyVecEnv

    import tasks
    from runtime.agents import linear_schedule
    from runtime.config import AgentConfig

    spec = tasks.get_task("cw10", task)
    a = AgentConfig()
    env = DummyVecEnv([lambda r=r: spec.make_env(seed + r) for r in range(8)])
    t0 = time.perf_counter()
    model = sbx.TQC(
        "MlpPolicy", env, learning_rate=linear_schedule(a.learning_rate_start, a.learning_rate_end),
        buffer_size=a.buffer_size, learning_starts=learning_starts, batch_size=a.batch_size, tau=a.tau,
        gamma=a.gamma, train_freq=a.train_every // 8, gradient_steps=a.gradient_steps, use_sde=a.use_sde,
        sde_sample_freq=a.sde_sample_freq, top_quantiles_to_drop_per_net=a.top_quantiles_to_drop_per_net,
        policy_kwargs={"net_arch": list(a.net_arch), "n_quantiles": a.n_quantiles}, seed=seed,
    )
    model.learn(total_timesteps=steps)
    wall = time.perf_counter() - t0
    env.close()
    return wall


def harness_run(task: str, steps: int, learning_starts: int, seed: int = 0) -> tuple[float, float]:
    """(total wall, wall of the final evaluation + checkpoint) of one `harness run` in-process."""
    from runtime import training
    from runtime.config import resolve_config

    out = tempfile.mkdtemp(prefix="bench-harness-")
    cfg = resolve_config({"task": task, "seed": seed, "steps": steps, "agent.learning_starts": learning_starts,
                          "eval.every": 10 * steps, "checkpoint.every": 10 * steps, "log.progress": False,
                          "log.tensorboard": False, "out": out})
    extra = {"t": 0.0}
    orig_finish = training.TrainingSession.finish

    def timed_finish(self: training.TrainingSession) -> None:
        t = time.perf_counter()
        orig_finish(self)
        extra["t"] += time.perf_counter() - t

    training.TrainingSession.finish = timed_finish  # type: ignore[method-assign]
    try:
        t0 = time.perf_counter()
        training.train(cfg, log=lambda *_: None)
        return time.perf_counter() - t0, extra["t"]
    finally:
        training.TrainingSession.finish = orig_finish  # type: ignore[method-assign]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--task", default="window-close")
    p.add_argument("--steps", type=int, default=6000)
    p.add_argument("--learning-starts", type=int, default=1000)
    p.add_argument("--repeats", type=int, default=2)
    a = p.parse_args()
    bare, full, loop = [], [], []
    for i in range(a.repeats):
        b = bare_sbx(a.task, a.steps, a.learning_starts)
        h, extra = harness_run(a.task, a.steps, a.learning_starts)
        bare.append(b)
        full.append(h)
        loop.append(h - extra)
        print(f"repeat {i}: bare {b:.1f}s ({a.steps / b:.1f} steps/s), harness {h:.1f}s total, "
              f"{h - extra:.1f}s without final eval+checkpoint ({a.steps / (h - extra):.1f} steps/s)", flush=True)
    mb, mf, ml = statistics.median(bare), statistics.median(full), statistics.median(loop)
    print(f"median: bare {a.steps / mb:.1f} steps/s; harness loop {a.steps / ml:.1f} steps/s "
          f"(overhead {100 * (ml - mb) / mb:+.1f}% of wall); harness incl. final eval+checkpoint "
          f"{100 * (mf - mb) / mb:+.1f}%")
    return 0


if __name__ == "__main__":
    sys.exit(main())
