"""MVR's costs on this machine: per-step reward, relabeling 10^6 transitions, and a whole run vs task-only.

    python benchmarks/mvr_costs.py micro                       # reward per step, relabel 1e6 (seconds)
    python benchmarks/mvr_costs.py run --steps 30000 --task window-close   # MVR (synthetic) vs task-only
    python benchmarks/mvr_costs.py run --steps 30000 --side-by-side        # both arms at once, a core each
    python benchmarks/mvr_costs.py fit                                     # s/epoch of a fit at |D| = 50..5000

The synthetic backbone scores segments from states, so the run comparison excludes the VLM's own cost
(rendering + ViCLIP encoding; see the backbone benchmark for clips/s): it measures what MVR adds.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1")


def micro(obs_dim: int) -> None:
    import torch
    from gymnasium import spaces

    from methods.mvr.relevance import NumpyRelevance, RelevanceModel
    from methods.mvr.reward import TabulatedReward
    from runtime.agents import ShapedReplayBuffer
    from runtime.shaping import shaped_reward

    torch.manual_seed(0)
    f = NumpyRelevance(RelevanceModel(obs_dim))
    rng = np.random.default_rng(0)
    ref = f(rng.normal(size=(640, obs_dim)).astype(np.float32))
    t = time.perf_counter()
    table = TabulatedReward(ref)
    t_table = time.perf_counter() - t

    def reward(x: np.ndarray) -> np.ndarray:
        return table(f(x))

    batch = rng.normal(size=(8, obs_dim)).astype(np.float32)
    for _ in range(50):
        reward(batch)
    n = 5000
    t = time.perf_counter()
    for _ in range(n):
        reward(batch)
    per_call = (time.perf_counter() - t) / n
    buf = ShapedReplayBuffer(1_000_000, spaces.Box(-np.inf, np.inf, (obs_dim,)), spaces.Box(-1, 1, (4,)), n_envs=8)
    buf.observations[:] = rng.normal(size=buf.observations.shape).astype(np.float32)
    buf.task_rewards[:] = rng.normal(size=buf.task_rewards.shape).astype(np.float32)
    buf.full = True
    t = time.perf_counter()
    count = buf.relabel(lambda obs, r_task, bonus: shaped_reward(r_task, reward(obs), 0.1, 1.0, bonus))
    t_relabel = time.perf_counter() - t
    print(f"obs_dim {obs_dim}: table build {1e3 * t_table:.1f} ms (4097 points x {len(ref)} reference states); "
          f"reward for 8 states {1e6 * per_call:.0f} us per env step; relabel {count:,} transitions {t_relabel:.2f} s")


def fit_epochs(sizes: list[int], obs_dim: int) -> None:
    """Seconds per epoch of the relevance-model fit at paper widths, segment minibatches vs independent pairs."""
    import torch

    from methods.mvr.data import SegmentDataset
    from methods.mvr.relevance import RelevanceModel
    from methods.mvr.trainer import FitSettings, fit, steps_per_epoch

    print("| segments in D | sampling | steps/epoch | s/epoch |\n|---:|---|---:|---:|")
    for n in sizes:
        rng = np.random.default_rng(0)
        data = SegmentDataset(max(n, 1))
        data.add(rng.normal(size=(n, 64, obs_dim)).astype(np.float32), np.zeros(n, int),
                 rng.normal(size=(n, 768)).astype(np.float32), rng.normal(size=n).astype(np.float32), np.arange(n))
        for spb, label in ((24, "all pairs of 24 segments"), (0, "256 independent pairs")):
            torch.manual_seed(0)
            model = RelevanceModel(obs_dim)
            opt = torch.optim.AdamW(model.parameters(), lr=5e-4, weight_decay=1e-3)
            s = FitSettings(segments_per_batch=spb, max_epochs=1, device="cpu")
            t = time.perf_counter()
            fit(model, opt, data, s, rng)
            steps = steps_per_epoch(len(data.split(s.val_fraction, np.random.default_rng(0))[0]), s)
            print(f"| {n} | {label} | {steps} | {time.perf_counter() - t:.2f} |", flush=True)


def one_arm(method: str, task: str, steps: int, update_every: int) -> dict[str, Any]:
    """Train one arm in this process; its wall time and run directory."""
    from runtime.config import resolve_config
    from runtime.training import train

    common = {"task": task, "steps": steps, "log.progress": False, "log.tensorboard": False,
              "eval.every": 10 * steps, "checkpoint.every": 10 * steps}
    extra = {"vlm.backbone": "synthetic", "mvr.update_every": update_every} if method == "mvr" else {}
    out = tempfile.mkdtemp(prefix=f"bench-{method}-")
    cfg = resolve_config({**common, **extra, "method": method, "out": out})
    t = time.perf_counter()
    result = train(cfg, log=lambda *_: None)
    return {"method": method, "wall": time.perf_counter() - t, "path": str(result.path)}


def report(arms: list[dict[str, Any]], steps: int) -> None:
    from runtime.runs import RunDir

    walls = {a["method"]: a["wall"] for a in arms}
    for a in arms:
        print(f"{a['method']}: {a['wall']:.1f} s for {steps} steps ({steps / a['wall']:.1f} steps/s) -> {a['path']}",
              flush=True)
        if a["method"] == "mvr":
            for row in RunDir(Path(a["path"])).read_updates():
                keys = ("dataset_size", "reference_size", "skipped_too_few_segments", "epochs", "fit_s",
                        "relabeled", "relabel_s", "val_pair_accuracy")
                print(f"  update at step {row['step']:.0f}: "
                      + ", ".join(f"{k}={row[k]:.3g}" for k in keys if k in row))
    print(f"MVR overhead over task-only (VLM excluded): {100 * (walls['mvr'] / walls['task-only'] - 1):+.1f}%")


def run(task: str, steps: int, update_every: int, side_by_side: bool) -> None:
    methods = ("task-only", "mvr")
    if not side_by_side:
        report([one_arm(m, task, steps, update_every) for m in methods], steps)
        return
    # both arms at once, each pinned to its own core, so machine load falls on both alike
    cores = sorted(os.sched_getaffinity(0))
    if len(cores) < 2:
        raise SystemExit("--side-by-side needs two cores")
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    procs = []
    for core, method in zip(cores, methods, strict=False):
        cmd = [sys.executable, __file__, "arm", method, "--task", task, "--steps", str(steps),
               "--update-every", str(update_every)]
        procs.append(subprocess.Popen(["taskset", "-c", str(core), *cmd], stdout=subprocess.PIPE, text=True,
                                      env=env))
    arms = []
    for p in procs:
        out, _ = p.communicate()
        if p.returncode:
            raise SystemExit(f"an arm failed (exit {p.returncode})")
        arms.append(json.loads(out.strip().splitlines()[-1]))
    report(arms, steps)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="what", required=True)
    m = sub.add_parser("micro")
    m.add_argument("--obs-dims", type=int, nargs="+", default=[39, 77])
    fe = sub.add_parser("fit", help="seconds per epoch of one relevance-model fit")
    fe.add_argument("--sizes", type=int, nargs="+", default=[50, 500, 5000])
    fe.add_argument("--obs-dim", type=int, default=39)
    r = sub.add_parser("run")
    r.add_argument("--task", default="window-close")
    r.add_argument("--steps", type=int, default=30_000)
    r.add_argument("--update-every", type=int, default=10_000)
    r.add_argument("--side-by-side", action="store_true", help="run both arms at once, one core each")
    one = sub.add_parser("arm", help="(internal) one arm of --side-by-side, printing JSON")
    one.add_argument("method", choices=["task-only", "mvr"])
    one.add_argument("--task", default="window-close")
    one.add_argument("--steps", type=int, default=30_000)
    one.add_argument("--update-every", type=int, default=10_000)
    a = p.parse_args()
    if a.what == "micro":
        for d in a.obs_dims:
            micro(d)
    elif a.what == "fit":
        fit_epochs(a.sizes, a.obs_dim)
    elif a.what == "arm":
        print(json.dumps(one_arm(a.method, a.task, a.steps, a.update_every)))
    else:
        run(a.task, a.steps, a.update_every, a.side_by_side)
    return 0


if __name__ == "__main__":
    sys.exit(main())
