"""The oracle ladder: does a known-good signal, carried through each method's pipeline, change learning?

Grid ``oracle-ladder`` (`experiments.grids`), the oracle study's reduced agent settings
(`experiments.study_settings.REDUCED`, the same for every arm), 10^5 steps, evaluation every 10^4:

- A TQC-Dense (positive control), B TQC-Sparse (negative control);
- C the success flag plus ``w * progress(s)`` straight from the oracle (method ``oracle``: no VLM, no f, no D_ref),
  at MVR's w = 0.1 and at w = 1;
- D MVR-Sparse with the synthetic oracle VLM, E MVR-Sparse with the null VLM (U(0, 1), no task knowledge);
- F MVR-Dense with the oracle VLM.

Rung 0 (``--experts``): MetaWorld's scripted expert policies on the harness's own envs: the oracle's progress on
their episodes rises to 1 and they succeed, so the oracle is right. The run directories live outside the work tree
(default ``~/mvr-runs/oracle-ladder``), so the grid can run in parts (``--tasks``, ``--methods``) and resumes.

    .venv/bin/python benchmarks/oracle_ladder.py --experts                 # rung 0 (a minute)
    .venv/bin/python benchmarks/oracle_ladder.py                            # the grid (resumes) + report
    .venv/bin/python benchmarks/oracle_ladder.py --tasks window-close --methods task-only
    .venv/bin/python benchmarks/oracle_ladder.py --report-only              # report, curves, diagnostics
    .venv/bin/python benchmarks/oracle_ladder.py --measure                  # where MVR's signal goes (finished runs)
    .venv/bin/python benchmarks/oracle_ladder.py --gpu --print              # the paper-settings version (one GPU)

The code-calibration grid (``oracle-ladder-code``, the default) runs in parts by arm (``--arms B,E``: those arms'
blocks with their own seeds; ``--seeds`` replaces every arm's). Its report (``reports.ladder``) merges the runs under
``--out``, the ladder's own records kept in the report folder (``ladder_runs.csv``, ``ladder_refits.csv``: runs whose
directories are gone) and the first ladder's recorded runs of the arms it shares (``--records``; its MVR-Sparse is
D-paper), and writes the records back, so the report regenerates without the run directories.

    .venv/bin/python benchmarks/oracle_ladder.py --fit-frozen --tasks handle-press-side --arms D,frozen,E
    .venv/bin/python benchmarks/oracle_ladder.py --report-only --out ~/mvr-runs/oracle-ladder-code
"""

from __future__ import annotations

import argparse
import csv
import os
import shlex
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from experiments import GRIDS as EXPERIMENT_GRIDS
from experiments import Block
from experiments.study_settings import CODE_REDUCED, REDUCED, report_argv
from reports.ladder import iqm_ci
from reports.load import RunRecord
from reports.study_runs import column, diagnostics, study_runs

GRIDS = ("oracle-ladder-code", "oracle-ladder")
"""The ladder at MVR's code calibration (issue 32, the default) and the first ladder (issue 25, as recorded)."""
FIT_FROZEN_KEYS = ("mvr.",)
"""The settings the frozen arm's probe fit shares with the runs (f's size, batch, pairs): the ``mvr.*`` ones."""
PAPER_AGENT = {
    # the paper's TQC (MVR's code on SBX): 8 envs, [256, 256, 256], 16 gradient steps per 16 transitions; MVR as REDUCED
    **{k: v for k, v in CODE_REDUCED.items() if not k.startswith(("env.", "agent."))},
    "env.n_envs": "8", "agent.net_arch": "256,256,256", "agent.gradient_steps": "16",
    "agent.learning_starts": "2000", "agent.buffer_size": "100000",
    "eval.every": "5000", "eval.episodes": "5", "checkpoint.every": "10000",
}
"""The GPU version: paper agent settings; sized by ``--gpu`` (fewer steps and arms) to fit 8 minutes on one GPU."""
GPU_STEPS = 20_000
GPU_FILTER = ("--tasks", "window-close", "--seeds", "0", "--methods", "task-only,mvr,oracle")
"""One seed of every arm on window-close (10 runs at the code grid; fit the frozen reward first: --fit-frozen)."""


def arm_name(method: str, variant: str) -> str:
    """The arm letter of a run of ``method`` and ``variant`` (with its label; "-" for the method itself)."""
    if method == "task-only":
        return "B" if variant.startswith("sparse") else "A"
    if method == "oracle":
        return "C"
    if method == "mvr":
        if "null" in variant:
            return "E"
        return "D" if variant.startswith("sparse") else "F"
    return "?"


ARM_CHOICES = ("A", "B", "C", "D", "D-biased", "D-paper", "frozen", "E", "F")
"""The code grid's arms as ``--arms`` names them (C: both weights)."""


def block_arm(block: Block) -> str:
    """The arm of one of the code grid's blocks (`reports.ladder.arm` on the column its runs are filed under)."""
    from reports.ladder import arm

    method = block.methods[0]
    if method == "oracle":
        return "C"
    column = (block.variants[0] or "-") + "".join(f"+{k}={v[0]}" for k, v in block.axes)
    return arm(method, column)


def only_arms(grid: str, arms: list[str]) -> None:
    """Narrow the named grid, for this process's sweep, to the blocks of ``arms`` (their run ids and folders are
    the full grid's: the blocks are the same objects)."""
    unknown = sorted(set(arms) - set(ARM_CHOICES))
    if unknown:
        raise SystemExit(f"--arms: unknown arm(s) {', '.join(unknown)}; valid: {', '.join(ARM_CHOICES)}")
    full = EXPERIMENT_GRIDS[grid]
    EXPERIMENT_GRIDS[grid] = replace(full, blocks=tuple(b for b in full.blocks if block_arm(b) in arms))


def sweep_argv(grid: str, steps: int, workers: int, out: str, sets: dict[str, str], filters: list[str]) -> list[str]:
    argv = ["sweep", "--grid", grid, "--steps", str(steps), "--workers", str(workers), "--out", out, *filters]
    for key, value in sets.items():
        argv += ["--set", f"{key}={value}"]
    return argv


ROOT = Path(__file__).resolve().parents[1]


def fit_frozen(out: str, tasks: list[str], sets: dict[str, str]) -> None:
    """The frozen arm's f: fitted once on each task's probe set, scored by the clean oracle, with the runs' MVR
    settings (the code calibration, the ladder's f), saved to ``OUT/frozen-rewards/cw10/<task>``."""
    from experiments.grids import CLEAN_ORACLE, FROZEN_REWARDS
    from harness.probe.run import probe

    mvr = {k: v for k, v in sets.items() if k.startswith(FIT_FROZEN_KEYS)}
    for task in tasks:
        probe(suite="cw10", tasks=[task], method="mvr", sets={"variant": "sparse", **dict(CLEAN_ORACLE), **mvr},
              save_reward=Path(out) / FROZEN_REWARDS, workers=1)


def ladder_runs(out: Path, report_dir: Path, records: Path | None) -> list[Any]:
    """The code ladder's runs: those under ``out``, then the ladder's own records in ``report_dir`` (runs whose
    directories are gone), then the first ladder's recorded runs of the arms it shares (``records``)."""
    from reports.ladder import merge, runs_from_dirs, runs_from_ladder_records, runs_from_records

    first = runs_from_records(records) if records and records.is_file() else []
    return merge(runs_from_dirs(out), runs_from_ladder_records(report_dir), first)


def write_analysis(runs: list[Any], report_dir: Path) -> str:
    """arms.md, contrasts.md, refits.md and curves.* (`reports.ladder`) from the ladder's runs, and its records
    (``ladder_runs.csv``, ``ladder_refits.csv``) so a later report can regenerate without the run directories."""
    from reports.ladder import arm_table, contrast_table, curve_rows, curve_table, refit_table, write_ladder_records

    rows = curve_rows(runs)
    parts = {"arms.md": arm_table(runs), "contrasts.md": contrast_table(runs), "refits.md": refit_table(runs),
             "curves.md": curve_table(rows)}
    for name, text in parts.items():
        (report_dir / name).write_text(text)
    write_curves(rows, report_dir)
    write_ladder_records(runs, report_dir)
    return "\n".join(parts.values())


def write_curves(rows: list[dict[str, Any]], report_dir: Path) -> None:
    """curves.csv and curves.png from curve rows (task, arm, step, seeds, IQM and its interval)."""
    keys = ["task", "arm", "run", "step", "seeds", "success_iqm", "success_low", "success_high"]
    with (report_dir / "curves.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys, extrasaction="ignore", restval="")
        w.writeheader()
        w.writerows(rows)
    if rows:
        plot_curves(rows, report_dir / "curves.png")


def groups(out: str) -> dict[tuple[str, str, str], list[RunRecord]]:
    """(task, arm letter, method/column) -> its runs (`reports.study_runs`), those with an evaluation."""
    g: dict[tuple[str, str, str], list[RunRecord]] = {}
    for run in study_runs(out):
        if run.evals:
            g.setdefault((run.task, arm_name(run.method, column(run)), f"{run.method}/{column(run)}"), []).append(run)
    return g


def curves(out: str) -> tuple[str, list[dict[str, object]]]:
    """Success against steps per task and arm: IQM over seeds with its 95 % stratified-bootstrap interval; a
    Markdown table and CSV rows."""
    rows: list[dict[str, object]] = []
    lines = ["| task | arm | method/variant | seeds | success at each evaluation (IQM [95 % CI]) | over all evals |",
             "|---|---|---|---|---|---|"]
    for (task, arm, mv), runs in sorted(groups(out).items()):
        steps = sorted({e.step for r in runs for e in r.evals})
        cells = []
        for s in steps:
            vals = [e.success_rate for r in runs for e in r.evals if e.step == s]
            i = iqm_ci(vals)
            rows.append({"task": task, "arm": arm, "run": mv, "step": s, "seeds": len(vals), "success_iqm": i.point,
                         "success_low": i.low, "success_high": i.high})
            cells.append(f"{i.point:.2f} [{i.low:.2f}, {i.high:.2f}]")
        o = iqm_ci([float(np.mean([e.success_rate for e in r.evals])) for r in runs])
        lines.append(f"| {task} | {arm} | {mv} | {len(runs)} | {' '.join(cells)} | "
                     f"{o.point:.3f} [{o.low:.3f}, {o.high:.3f}] |")
    return "\n".join(lines) + "\n", rows


def plot_curves(rows: list[dict[str, object]], path: Path) -> None:
    """One panel per task: each arm's IQM success with its 95 % bootstrap band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = sorted({str(r["task"]) for r in rows})
    fig, axes = plt.subplots(1, max(1, len(tasks)), figsize=(6 * max(1, len(tasks)), 4), squeeze=False)
    for ax, task in zip(axes[0], tasks, strict=False):
        for arm, run in sorted({(str(r["arm"]), str(r.get("run", ""))) for r in rows if r["task"] == task}):
            rr = [r for r in rows if r["task"] == task and (r["arm"], r.get("run", "")) == (arm, run)]
            x = np.array([r["step"] for r in rr], float)
            m = np.array([r["success_iqm"] for r in rr], float)
            lo, hi = (np.array([r[k] for r in rr], float) for k in ("success_low", "success_high"))
            (line,) = ax.plot(x, m, label=f"{rr[0]['arm']} {run}".strip())
            ax.fill_between(x, lo, hi, color=line.get_color(), alpha=0.15)
        ax.set(title=task, xlabel="env steps", ylabel="success rate", ylim=(-0.05, 1.05))
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def expert_rung(tasks: list[str], episodes: int) -> str:
    """Rung 0: MetaWorld's scripted experts on the harness's envs, and the oracle's progress on their episodes.

    Progress at the first step, not at reset: MetaWorld's window-close returns a reset observation with the
    window's handle where the model left it (closed, d = 0.01 m) and the opened window only from the first step
    on, so its reset state reads as 80 % progress. The goal term (progress without the reach term) is what must
    reach 1 at success."""
    from tasks import get_task
    from tasks.metaworld.expert import scripted_expert
    from tasks.metaworld.progress import ORACLES, REACH_WEIGHT, reach_progress

    lines = ["| task | episodes | success at the final step | success at some step | progress at step 1 | "
             "max progress | final progress | goal term at first success | steps to first success |",
             "|---|---|---|---|---|---|---|---|---|"]
    for name in tasks:
        spec = get_task("cw10", name)
        policy = scripted_expert(name)
        succ, p1, pmax, pend, gfirst, tfirst = [], [], [], [], [], []
        for ep in range(episodes):
            env = spec.make_env(1000 + ep)
            obs, _ = env.reset()
            states, first, info = [], None, {}
            for t in range(spec.episode_steps):
                obs, _, _, _, info = env.step(np.clip(policy.get_action(obs), -1, 1))
                states.append(obs.astype(np.float32))
                if first is None and info.get("success", 0.0) > 0:
                    first = t
            env.close()
            x = np.stack(states)
            prog = np.asarray(spec.progress(x), np.float64)
            goal = (prog - REACH_WEIGHT * reach_progress(x, ORACLES[name].tool)) / (1.0 - REACH_WEIGHT)
            succ.append(float(info.get("success", 0.0)))
            p1.append(float(prog[0]))
            pmax.append(float(prog.max()))
            pend.append(float(prog[-1]))
            if first is not None:
                gfirst.append(float(goal[first]))
                tfirst.append(first + 1)

        def m(x: list[float]) -> str:
            return f"{np.mean(x):.3f}" if x else "–"

        ever = [1.0] * len(tfirst) + [0.0] * (episodes - len(tfirst))
        lines.append(f"| {name} | {episodes} | {m(succ)} | {m(ever)} | {m(p1)} | {m(pmax)} | {m(pend)} | {m(gfirst)} | "
                     f"{m(tfirst)} |")
    return "\n".join(lines) + "\n"


def main() -> int:
    from experiments.grids import LADDER_TASKS

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--grid", default=GRIDS[0], choices=GRIDS,
                   help="oracle-ladder-code: MVR at its code's calibration (issue 32); oracle-ladder: the first one")
    p.add_argument("--steps", type=int, default=100_000)
    p.add_argument("--fit-frozen", action="store_true",
                   help="first fit the frozen arm's f on each task's probe set (harness probe --save-reward) into "
                        "OUT/frozen-rewards/cw10/<task>")
    p.add_argument("--records", default="reports/examples/oracle-ladder/long_table.csv",
                   help="the first ladder's recorded runs: its A, B and C runs (unchanged settings) count where no "
                        "new run of that seed exists ('' for none)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", default=None, help="run directories (default ~/mvr-runs/GRID; --gpu: that + '-gpu')")
    p.add_argument("--report-dir", default=None, help="report folder (default reports/examples/GRID[-gpu])")
    p.add_argument("--tasks", default=None, help="run only these ladder tasks (comma list)")
    p.add_argument("--methods", default=None, help="run only these methods (task-only, oracle, mvr)")
    p.add_argument("--seeds", default=None, help="run only these seeds (e.g. 0-2); replaces every arm's seeds")
    p.add_argument("--arms", default=None, help="run only these arms of the code grid (comma list of "
                   f"{', '.join(ARM_CHOICES)}): the grid's blocks of those arms, with their own seeds")
    p.add_argument("--experts", action="store_true", help="rung 0 only: the scripted experts and the oracle")
    p.add_argument("--expert-episodes", type=int, default=10)
    p.add_argument("--measure", action="store_true",
                   help="measure MVR's reward in the finished MVR runs (benchmarks/oracle_ladder_measure.py)")
    p.add_argument("--gpu", action="store_true",
                   help=f"the paper's agent settings, {GPU_STEPS} steps, window-close seed 0 (sized for 8 minutes)")
    p.add_argument("--print", action="store_true", help="print the harness commands and stop")
    p.add_argument("--report-only", action="store_true", help="only rebuild the report from existing runs")
    a = p.parse_args()
    suffix = "-gpu" if a.gpu else ""  # the GPU version's runs have other settings: never the same folders
    a.out = str(Path(a.out or Path.home() / "mvr-runs" / f"{a.grid}{suffix}").resolve())
    a.report_dir = str(Path(a.report_dir or f"reports/examples/{a.grid}{suffix}").resolve())
    code = a.grid == "oracle-ladder-code"
    if a.experts:
        text = expert_rung(list(LADDER_TASKS), a.expert_episodes)
        Path(a.report_dir).mkdir(parents=True, exist_ok=True)
        (Path(a.report_dir) / "experts.md").write_text(text)
        print(text)
        return 0
    if a.measure:  # its own script: measurements load every trained agent
        tasks = ",".join(t for t in LADDER_TASKS if not a.tasks or t in a.tasks.split(","))
        return subprocess.call([sys.executable, str(ROOT / "benchmarks" / "oracle_ladder_measure.py"), "--out", a.out,
                                "--report-dir", a.report_dir, "--tasks", tasks])
    filters: list[str] = []
    for flag, value in (("--tasks", a.tasks), ("--methods", a.methods), ("--seeds", a.seeds)):
        if value:
            filters += [flag, value]
    sets, steps = (CODE_REDUCED if code else REDUCED), a.steps
    if a.gpu:
        sets, steps = PAPER_AGENT, GPU_STEPS
        filters = filters or list(GPU_FILTER)
        # several JAX processes share the one GPU: each takes memory as it needs it, not 75 % up front
        os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")
    sweep, report = sweep_argv(a.grid, steps, a.workers, a.out, sets, filters), report_argv(a.out, a.report_dir)
    if a.print:
        print("harness " + shlex.join(sweep))
        print("harness " + shlex.join(report))
        return 0
    from harness.cli import main as harness

    if a.arms:
        only_arms(a.grid, a.arms.split(","))
    t0 = time.time()
    if code and a.fit_frozen:
        fit_frozen(a.out, [t for t in LADDER_TASKS if not a.tasks or t in a.tasks.split(",")], sets)
    Path(a.out).mkdir(parents=True, exist_ok=True)
    os.chdir(a.out)  # the frozen arm's reward_from is relative to the run root (experiments.grids.FROZEN_REWARDS)
    if not a.report_only:
        rc = harness(sweep)
        if rc != 0:
            print(f"the sweep failed (exit {rc}); the report is not written", file=sys.stderr)
            return rc
    out_dir = Path(a.report_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    runs = ladder_runs(Path(a.out), out_dir, Path(ROOT / a.records) if a.records else None) if code else []
    rc = harness(report)
    if code:
        print(write_analysis(runs, out_dir))
    else:
        table, rows = curves(a.out)
        write_curves(rows, out_dir)
        (out_dir / "curves.md").write_text(table)
        print(table)
    diag = diagnostics(a.out)
    (out_dir / "diagnostics.md").write_text(diag)
    print(diag)
    print(f"{(time.time() - t0) / 60:.1f} min", file=sys.stderr)
    return rc


if __name__ == "__main__":
    sys.exit(main())
