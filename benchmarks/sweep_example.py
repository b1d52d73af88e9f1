"""Sweep example: a small real sweep on this machine, then its report in ``reports/examples/``.

Task-only TQC and MVR with the synthetic backbone (a test instrument, not a VLM: its scores come from the
task's progress function) on CW10 window-close and faucet-close, seeds 0 and 1, a reduced budget and reduced
agent settings, on the local backend with two workers (one core each). Regenerate everything with:

    .venv/bin/python benchmarks/sweep_example.py                 # sweep (resumes / skips done runs) + report
    .venv/bin/python benchmarks/sweep_example.py --dry-run       # the eight runs only

which runs exactly these two commands (``--print`` shows them):

    harness sweep --tasks window-close,faucet-close --methods task-only,mvr --backbones synthetic --seeds 0-1 \
        --steps 20000 --set ... --workers 2 --out runs/sweep-example
    harness report runs/sweep-example --out reports/examples --format md --format latex --format csv \
        --format png --with-references paper

``--analyze`` adds the reward-quality study and the ranked frames of the MVR runs (``--print --analyze`` shows
the commands), per task:

    harness analyze runs/sweep-example/cw10/<task>/mvr/seed0 runs/sweep-example/cw10/<task>/mvr/seed1 \
        --episodes 100 --out reports/examples/analysis/<task>
    harness inspect runs/sweep-example/cw10/<task>/mvr/seed0 --k 6 --out reports/examples/inspect/<task>

The run directories (checkpoints, TensorBoard) stay under ``runs/`` (git-ignored); only the report's small
text files and plots land in ``reports/examples/``.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import time

REDUCED = {
    # agent: smaller networks and batches, fewer gradient steps than the paper's (256x3, 256, 16 per 16)
    "env.n_envs": "4", "agent.net_arch": "64,64", "agent.batch_size": "128", "agent.gradient_steps": "4",
    "agent.learning_starts": "2000", "agent.buffer_size": "100000",
    # evaluation and checkpoints scaled to the budget
    "eval.every": "5000", "eval.episodes": "5", "checkpoint.every": "5000", "checkpoint.save_buffer": "true",
    # MVR: refit every 5000 steps (the paper: 100k), smaller relevance model and epochs
    "mvr.update_every": "5000", "mvr.hidden": "128", "mvr.embed_dim": "64", "mvr.pairs_per_epoch": "2560",
    "mvr.max_epochs": "10", "mvr.render_every": "3",
    "log.progress": "false", "log.tensorboard": "false",
}


def sweep_argv(steps: int, workers: int, out: str) -> list[str]:
    """``harness sweep`` arguments of the example."""
    argv = ["sweep", "--tasks", "window-close,faucet-close", "--methods", "task-only,mvr", "--backbones", "synthetic",
            "--seeds", "0-1", "--steps", str(steps), "--workers", str(workers), "--out", out]
    for key, value in REDUCED.items():
        argv += ["--set", f"{key}={value}"]
    return argv


def report_argv(out: str, report_dir: str) -> list[str]:
    """``harness report`` arguments of the example."""
    return ["report", out, "--out", report_dir, "--format", "md", "--format", "latex", "--format", "csv",
            "--format", "png", "--with-references", "paper"]


TASKS = ("window-close", "faucet-close")


def analysis_argvs(out: str, report_dir: str, episodes: int = 100) -> list[list[str]]:
    """``harness analyze`` and ``harness inspect`` arguments for the example's MVR runs, per task."""
    argvs = []
    for task in TASKS:
        runs = [f"{out}/cw10/{task}/mvr/seed{s}" for s in (0, 1)]
        argvs.append(["analyze", *runs, "--episodes", str(episodes), "--out", f"{report_dir}/analysis/{task}"])
        argvs.append(["inspect", runs[0], "--k", "6", "--out", f"{report_dir}/inspect/{task}"])
    return argvs


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=20_000, help="environment steps per run")
    p.add_argument("--workers", type=int, default=2, help="runs at a time (one core each)")
    p.add_argument("--out", default="runs/sweep-example", help="root of the run directories")
    p.add_argument("--report-dir", default="reports/examples", help="where the report goes")
    p.add_argument("--dry-run", action="store_true", help="list the runs and stop")
    p.add_argument("--print", action="store_true", help="print the harness commands and stop")
    p.add_argument("--analyze", action="store_true",
                   help="then harness analyze and harness inspect the MVR runs (reports/examples/analysis, inspect)")
    p.add_argument("--episodes", type=int, default=100, help="episodes per run for harness analyze")
    a = p.parse_args()
    sweep, report = sweep_argv(a.steps, a.workers, a.out), report_argv(a.out, a.report_dir)
    extra = analysis_argvs(a.out, a.report_dir, a.episodes) if a.analyze else []
    if a.print:
        for argv in (sweep, report, *extra):
            print("harness " + shlex.join(argv))
        return 0
    from harness.cli import main as harness

    if a.dry_run:
        return harness([*sweep, "--dry-run"])
    t0 = time.time()
    rc = harness(sweep)
    sweep_wall = time.time() - t0
    if rc != 0:
        print(f"the sweep failed (exit {rc}); the report is not written", file=sys.stderr)
        return rc
    rc = harness(report)
    print(f"sweep {sweep_wall / 60:.1f} min wall, report {time.time() - t0 - sweep_wall:.0f} s", file=sys.stderr)
    for argv in extra:
        rc = rc or harness(argv)
    return rc


if __name__ == "__main__":
    sys.exit(main())
