"""Env-steps/s of `harness run` (task-only TQC) against a bare `sbx.TQC.learn()` with the same hyperparameters.

Both train on the same CW10 task with the paper's agent settings (8 envs, batch 256, 16 gradient steps
every 16 transitions, [256]*3 nets, 50 quantiles, gSDE) for ``--steps`` steps; arms alternate
(bare, harness, bare, harness, ...) so machine load affects both alike. Each arm's wall is split in three:

- **setup**: building the envs and the agent (bare); config, run directory, provenance, the 8 training envs, the
  evaluation env and the agent (harness). MetaWorld's MT1 env takes about 0.7 s to build, so this is seconds;
- **loop**: ``learn()`` itself, the training loop: the headline ratio compares these;
- **final**: the harness's final evaluation and checkpoint (its protocol; the bare arm has none).

The same script measures an older commit's tree (``PYTHONPATH=<old checkout>``), whose one-run modules were in
``harness/`` instead of ``runtime/``, so a before/after comparison runs one definition of the numbers.

    python benchmarks/speed_vs_sbx.py --task window-close --steps 6000 --learning-starts 1000 --repeats 3
"""

from __future__ import annotations

import argparse
import importlib
import os
import statistics
import sys
import tempfile
import time
from dataclasses import dataclass
from types import ModuleType

os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1")


def _module(*names: str) -> ModuleType:
    """The first of ``names`` that imports: an older commit's layout (``harness/``) first, because this checkout's
    editable install would otherwise serve its own ``runtime/`` to an older tree on ``PYTHONPATH``."""
    for name in names:
        try:
            return importlib.import_module(name)
        except ImportError:
            continue
    raise ImportError(f"none of {', '.join(names)} imports")


@dataclass
class Wall:
    """One arm's seconds: setup, the training loop, and the harness's final evaluation + checkpoint."""

    setup: float
    loop: float
    final: float = 0.0


def bare_sbx(task: str, steps: int, learning_starts: int, seed: int = 0) -> Wall:
    import sbx
    from stable_baselines3.common.vec_env import DummyVecEnv

    import tasks

    linear_schedule = _module("harness.agents", "runtime.agents").linear_schedule
    a = _module("harness.config", "runtime.config").AgentConfig()
    spec = tasks.get_task("cw10", task)
    t0 = time.perf_counter()
    env = DummyVecEnv([lambda r=r: spec.make_env(seed + r) for r in range(8)])
    model = sbx.TQC(
        "MlpPolicy", env, learning_rate=linear_schedule(a.learning_rate_start, a.learning_rate_end),
        buffer_size=a.buffer_size, learning_starts=learning_starts, batch_size=a.batch_size, tau=a.tau,
        gamma=a.gamma, train_freq=a.train_every // 8, gradient_steps=a.gradient_steps, use_sde=a.use_sde,
        sde_sample_freq=a.sde_sample_freq, top_quantiles_to_drop_per_net=a.top_quantiles_to_drop_per_net,
        policy_kwargs={"net_arch": list(a.net_arch), "n_quantiles": a.n_quantiles}, seed=seed,
    )
    t1 = time.perf_counter()
    model.learn(total_timesteps=steps)
    wall = Wall(t1 - t0, time.perf_counter() - t1)
    env.close()
    return wall


def harness_run(task: str, steps: int, learning_starts: int, seed: int = 0) -> Wall:
    """One `harness run` in-process, its wall split as `Wall` (timers wrap the session's learn and finish)."""
    training = _module("harness.training", "runtime.training")
    session = _module("harness.training", "runtime.session")
    resolve_config = _module("harness.config", "runtime.config").resolve_config
    out = tempfile.mkdtemp(prefix="bench-harness-")
    cfg = resolve_config({"task": task, "seed": seed, "steps": steps, "agent.learning_starts": learning_starts,
                          "eval.every": 10 * steps, "checkpoint.every": 10 * steps, "log.progress": False,
                          "log.tensorboard": False, "out": out})
    cls = session.TrainingSession
    spent = {"learn": 0.0, "finish": 0.0}
    originals = {name: getattr(cls, name) for name in spent}

    def timed(name: str):  # noqa: ANN202
        def run(self: object) -> None:
            t = time.perf_counter()
            originals[name](self)
            spent[name] += time.perf_counter() - t
        return run

    for name in spent:  # a benchmark's timers on the class, removed in finally
        setattr(cls, name, timed(name))
    try:
        t0 = time.perf_counter()
        training.train(cfg, log=lambda *_: None)
        total = time.perf_counter() - t0
    finally:
        for name, fn in originals.items():
            setattr(cls, name, fn)
    # finish() runs inside learn() (the callback's training end): the loop is learn() without it
    return Wall(total - spent["learn"], spent["learn"] - spent["finish"], spent["finish"])


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--task", default="window-close")
    p.add_argument("--steps", type=int, default=6000)
    p.add_argument("--learning-starts", type=int, default=1000)
    p.add_argument("--repeats", type=int, default=2)
    a = p.parse_args()
    bare: list[Wall] = []
    harn: list[Wall] = []
    n = a.steps
    for i in range(a.repeats):
        b = bare_sbx(a.task, n, a.learning_starts)
        h = harness_run(a.task, n, a.learning_starts)
        bare.append(b)
        harn.append(h)
        print(f"repeat {i}: bare setup {b.setup:.1f}s loop {b.loop:.1f}s ({n / b.loop:.1f} steps/s) | harness setup "
              f"{h.setup:.1f}s loop {h.loop:.1f}s ({n / h.loop:.1f} steps/s) final {h.final:.1f}s | loop ratio "
              f"{b.loop / h.loop:.3f}, with setup {(b.setup + b.loop) / (h.setup + h.loop):.3f}", flush=True)
    mb, mh = statistics.median(w.loop for w in bare), statistics.median(w.loop for w in harn)
    ratios = [b.loop / h.loop for b, h in zip(bare, harn, strict=True)]
    with_setup = [(b.setup + b.loop) / (h.setup + h.loop) for b, h in zip(bare, harn, strict=True)]
    print(f"median: bare loop {n / mb:.1f} steps/s, harness loop {n / mh:.1f} steps/s; loop ratio harness/bare "
          f"{statistics.median(ratios):.3f}; with setup {statistics.median(with_setup):.3f}; harness setup "
          f"{statistics.median(w.setup for w in harn):.1f}s vs bare {statistics.median(w.setup for w in bare):.1f}s; "
          f"harness final eval + checkpoint {statistics.median(w.final for w in harn):.1f}s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
