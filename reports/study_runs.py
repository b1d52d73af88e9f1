"""The CW10 runs of a study (the oracle study, the ladders) read through `reports.load`, and the oracle study's
diagnostics table over them: success, dense return, wall time and MVR's per-refit diagnostics (updates.csv)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from core.run_format import CONFIG_FILE, UPDATES_FILE, read_table
from reports.load import RunRecord, load_runs


def study_runs(out: str | Path, finished: bool = False) -> list[RunRecord]:
    """The CW10 runs under ``out`` (every run directory, or only the finished ones), sorted by path; [] if none."""
    root = Path(out)
    if not root.is_dir() or not any(root.rglob(CONFIG_FILE)):
        return []
    return [r for r in load_runs(root) if r.suite == "cw10" and (r.complete or not finished)]


def column(run: RunRecord) -> str:
    """The run's column under its method folder (``sparse+vlm=null``; "-" for the method itself)."""
    return run.variant or "-"


def diagnostics(out: str | Path) -> str:
    """Per arm and task: success (final and over all evaluations), the final dense return (the eval env keeps
    MetaWorld's dense reward), wall time, and MVR's diagnostics averaged over its refits (updates.csv)."""
    lines = ["| task | arm | seeds | final success (mean) | success over all evals | final dense return | wall (min) | "
             "corr(f, return) | corr(f, success) | corr(psi, success) | |D_ref| | fresh abs r_VLM: first / last |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    groups: dict[tuple[str, str], list[RunRecord]] = {}
    for run in study_runs(out):
        groups.setdefault((run.task, f"{run.method}/{column(run)}"), []).append(run)
    nan = float("nan")
    for (task, arm), runs in sorted(groups.items()):
        final, every, ret, wall, cr, cf, cp, dref, first, last = [], [], [], [], [], [], [], [], [], []
        for run in runs:
            ev = run.evals
            if ev:
                final.append(ev[-1].success_rate)
                every.append(float(np.mean([e.success_rate for e in ev])))
                ret.append(ev[-1].return_mean)
            if run.summary:
                wall.append(float(run.summary.get("wall_time_s", nan)) / 60)
            up = read_table(run.path / UPDATES_FILE)
            if up:
                cr += [r["corr_f_return"] for r in up if "corr_f_return" in r]
                cf += [r["corr_f_success"] for r in up if "corr_f_success" in r]
                cp += [r["corr_psi_success"] for r in up if "corr_psi_success" in r]
                dref.append(up[-1].get("reference_size", nan))
                fr = [r["fresh_abs_r_vlm"] for r in up if np.isfinite(r.get("fresh_abs_r_vlm", nan))]
                if fr:
                    first.append(fr[0])
                    last.append(fr[-1])

        def m(x: list[float]) -> str:
            x = [v for v in x if np.isfinite(v)]
            return f"{np.mean(x):.3f}" if x else "–"

        lines.append(f"| {task} | {arm} | {len(runs)} | {m(final)} | {m(every)} | {m(ret)} | {m(wall)} | {m(cr)} | "
                     f"{m(cf)} | {m(cp)} | {m(dref)} | {m(first)} / {m(last)} |")
    return "\n".join(lines) + "\n"
