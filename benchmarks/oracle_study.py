"""The oracle study: does a VLM signal that knows the task make sparse-reward learning work, and a
null VLM not?

Runs grid ``oracle`` (`experiments.grids`): TQC-Sparse, MVR-Sparse with the synthetic oracle (CW10's success
geometry, `tasks.metaworld.progress`) and with the null VLM (``synthetic.progress=null``: U(0, 1) per
segment, no task knowledge), MVR-no-reg-Sparse with the oracle; view bias 0.3 on az000, noise 0.05;
window-close and handle-press-side, seeds 0-2. Reduced agent settings (the same for every arm; `REDUCED`)
so that 24 runs of 10^5 steps fit on a 2-core machine. Then the harness's report (IQM and 95% stratified
bootstrap intervals) into ``reports/examples/oracle/`` and the diagnostics table (`diagnostics.md`).

    .venv/bin/python benchmarks/oracle_study.py             # sweep (resumes / skips done runs) + report
    .venv/bin/python benchmarks/oracle_study.py --print     # the harness commands it runs
"""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path

from experiments.study_settings import REDUCED, report_argv
from reports.study_runs import diagnostics


def sweep_argv(steps: int, workers: int, out: str) -> list[str]:
    argv = ["sweep", "--grid", "oracle", "--steps", str(steps), "--workers", str(workers), "--out", out]
    for key, value in REDUCED.items():
        argv += ["--set", f"{key}={value}"]
    return argv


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
