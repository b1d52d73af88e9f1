"""Learning benchmark: task-only TQC (paper hyperparameters) on CW10 tasks, success curve per run.

Runs `harness run` for each (task, seed), ``--parallel`` at a time (default 2: this machine's two cores,
JAX single-threaded), then prints and writes a Markdown table of success rate against steps.

    python benchmarks/learning_cw10.py --tasks window-close faucet-close --seeds 0 1 --steps 100000 \
        --out runs/bench-learning --md benchmarks/learning_cw10.md
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from reports.load import read_eval_csv


def run_one(task: str, seed: int, steps: int, eval_every: int, out: str) -> tuple[str, int, float, int]:
    cmd = [sys.executable, "-m", "harness.cli", "run", "--method", "task-only", "--suite", "cw10", "--task", task,
           "--seed", str(seed), "--steps", str(steps), "--set", f"eval.every={eval_every}",
           "--set", f"checkpoint.every={steps}", "--set", "log.progress=false", "--out", out]
    env = {**os.environ, "XLA_FLAGS": "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"}
    t0 = time.time()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if proc.returncode:
        print(proc.stdout[-2000:], proc.stderr[-2000:], file=sys.stderr)
    return task, seed, time.time() - t0, proc.returncode


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--tasks", nargs="+", default=["window-close", "faucet-close"])
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1])
    p.add_argument("--steps", type=int, default=100_000)
    p.add_argument("--eval-every", type=int, default=10_000)
    p.add_argument("--parallel", type=int, default=2)
    p.add_argument("--out", default="runs/bench-learning")
    p.add_argument("--md", default=None, help="write the Markdown table here")
    a = p.parse_args()
    jobs = [(t, s) for t in a.tasks for s in a.seeds]
    with ThreadPoolExecutor(a.parallel) as pool:
        results = list(pool.map(lambda j: run_one(j[0], j[1], a.steps, a.eval_every, a.out), jobs))
    lines = ["| task | seed | wall (min) | " + " | ".join(f"{k // 1000}k" for k in
                                                         range(a.eval_every, a.steps + 1, a.eval_every)) + " |"]
    lines.append("|" + "---|" * (3 + a.steps // a.eval_every))
    for task, seed, wall, rc in results:
        path = Path(a.out) / "cw10" / task / "task-only" / f"seed{seed}" / "eval.csv"
        succ = " | ".join(f"{r.success_rate:.1f}" for r in read_eval_csv(path))  # (no file yet: none)
        lines.append(f"| {task} | {seed} | {wall / 60:.1f}{'' if rc == 0 else ' (failed)'} | {succ} |")
    text = "\n".join(lines)
    print(text)
    if a.md:
        Path(a.md).write_text(text + "\n")
    return 0 if all(r[3] == 0 for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
