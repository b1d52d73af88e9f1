"""The oracle study: does a VLM signal that knows the task make sparse-reward learning work, and a
null VLM not?

Runs grid ``oracle`` (`experiments.grids`): TQC-Sparse, MVR-Sparse with the synthetic oracle (CW10's success
geometry, `tasks.metaworld.progress`) and with the null VLM (``vlm.synthetic_progress=null``: U(0, 1) per
segment, no task knowledge), MVR-no-reg-Sparse with the oracle; view bias 0.3 on az000, noise 0.05;
window-close and handle-press-side, seeds 0-2. Reduced agent settings (the same for every arm; `REDUCED`)
so that 24 runs of 10^5 steps fit on a 2-core machine. Then the harness's report (IQM and 95% stratified
bootstrap intervals) into ``reports/examples/oracle/`` and the diagnostics table (`diagnostics.md`).

    .venv/bin/python benchmarks/oracle_study.py             # sweep (resumes / skips done runs) + report
    .venv/bin/python benchmarks/oracle_study.py --print     # the harness commands it runs
"""

from __future__ import annotations

import argparse
import csv
import json
import shlex
import sys
import time
from pathlib import Path

import numpy as np

REDUCED = {
    # agent: the paper's TQC with smaller nets and batches and 4 (not 16) gradient steps per 16 transitions
    "env.n_envs": "4", "agent.net_arch": "64,64", "agent.batch_size": "128", "agent.gradient_steps": "4",
    "agent.learning_starts": "2000", "agent.buffer_size": "100000",
    "eval.every": "10000", "eval.episodes": "10", "checkpoint.every": "25000",
    # MVR: refit every 10^4 steps (the paper: 10^5, one refit in this budget), smaller f, fewer epochs
    "mvr.update_every": "10000", "mvr.hidden": "128", "mvr.embed_dim": "64", "mvr.pairs_per_epoch": "2560",
    "mvr.max_epochs": "10", "mvr.render_every": "3",
    "log.progress": "false", "log.tensorboard": "false",
}


def sweep_argv(steps: int, workers: int, out: str) -> list[str]:
    argv = ["sweep", "--grid", "oracle", "--steps", str(steps), "--workers", str(workers), "--out", out]
    for key, value in REDUCED.items():
        argv += ["--set", f"{key}={value}"]
    return argv


def report_argv(out: str, report_dir: str) -> list[str]:
    return ["report", out, "--out", report_dir, "--format", "md", "--format", "csv", "--format", "png",
            "--format", "latex"]


def read_rows(path: Path) -> list[dict[str, float]]:
    if not path.is_file():
        return []
    with path.open() as fh:
        return [{k: float(v) if v not in ("", None) else float("nan") for k, v in r.items()}
                for r in csv.DictReader(fh)]


def run_dirs(out: str, name: str = "meta.json") -> list[tuple[str, str, str, Path]]:
    """(task, method, variant or "-", run dir) of every CW10 run under ``out`` holding ``name``: a run directory is
    ``cw10/<task>/<method>/[<variant+label>/]seed<k>``."""
    found = []
    for f in sorted(Path(out).glob(f"cw10/**/seed*/{name}")):
        parts = f.parent.relative_to(Path(out) / "cw10").parts
        found.append((parts[0], parts[1], "/".join(parts[2:-1]) or "-", f.parent))
    return found


def diagnostics(out: str) -> str:
    """Per arm and task: success (final and over all evaluations), the final dense return (the eval env keeps
    MetaWorld's dense reward), wall time, and MVR's diagnostics averaged over its refits (updates.csv)."""
    lines = ["| task | arm | seeds | final success (mean) | success over all evals | final dense return | wall (min) | "
             "corr(f, return) | corr(f, success) | corr(psi, success) | |D_ref| | fresh abs r_VLM: first / last |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    groups: dict[tuple[str, str], list[Path]] = {}
    for task, method, variant, run in run_dirs(out):
        groups.setdefault((task, f"{method}/{variant}"), []).append(run)
    for (task, arm), runs in sorted(groups.items()):
        final, every, ret, wall, cr, cf, cp, dref, first, last = [], [], [], [], [], [], [], [], [], []
        for run in runs:
            ev = read_rows(run / "eval.csv")
            if ev:
                final.append(ev[-1].get("success_rate", float("nan")))
                every.append(float(np.mean([r.get("success_rate", float("nan")) for r in ev])))
                ret.append(ev[-1].get("return_mean", float("nan")))
            summ = run / "summary.json"
            if summ.is_file():
                wall.append(json.loads(summ.read_text()).get("wall_time_s", float("nan")) / 60)
            up = read_rows(run / "updates.csv")
            if up:
                cr += [r["corr_f_return"] for r in up if "corr_f_return" in r]
                cf += [r["corr_f_success"] for r in up if "corr_f_success" in r]
                cp += [r["corr_psi_success"] for r in up if "corr_psi_success" in r]
                dref.append(up[-1].get("reference_size", float("nan")))
                fr = [r["fresh_abs_r_vlm"] for r in up if np.isfinite(r.get("fresh_abs_r_vlm", float("nan")))]
                if fr:
                    first.append(fr[0])
                    last.append(fr[-1])

        def m(x: list[float]) -> str:
            x = [v for v in x if np.isfinite(v)]
            return f"{np.mean(x):.3f}" if x else "–"

        lines.append(f"| {task} | {arm} | {len(runs)} | {m(final)} | {m(every)} | {m(ret)} | {m(wall)} | {m(cr)} | "
                     f"{m(cf)} | {m(cp)} | {m(dref)} | {m(first)} / {m(last)} |")
    return "\n".join(lines) + "\n"


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=100_000)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", default="runs/oracle")
    p.add_argument("--report-dir", default="reports/examples/oracle")
    p.add_argument("--print", action="store_true", help="print the harness commands and stop")
    p.add_argument("--report-only", action="store_true", help="only rebuild the report from existing runs")
    a = p.parse_args()
    sweep, report = sweep_argv(a.steps, a.workers, a.out), report_argv(a.out, a.report_dir)
    if a.print:
        print("harness " + shlex.join(sweep))
        print("harness " + shlex.join(report))
        return 0
    from harness.cli import main as harness

    t0 = time.time()
    if not a.report_only:
        rc = harness(sweep)
        if rc != 0:
            print(f"the sweep failed (exit {rc}); the report is not written", file=sys.stderr)
            return rc
    rc = harness(report)
    text = diagnostics(a.out)
    Path(a.report_dir).mkdir(parents=True, exist_ok=True)
    (Path(a.report_dir) / "diagnostics.md").write_text(text)
    print(text)
    print(f"{(time.time() - t0) / 60:.1f} min", file=sys.stderr)
    return rc


if __name__ == "__main__":
    sys.exit(main())
