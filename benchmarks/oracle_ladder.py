"""The oracle ladder: does a known-good signal, carried through each method's pipeline, change learning?

Grid ``oracle-ladder`` (`experiments.grids`), the oracle study's reduced agent settings (`oracle_study.REDUCED`,
the same for every arm), 10^5 steps, evaluation every 10^4:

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
"""

from __future__ import annotations

import argparse
import csv
import os
import shlex
import sys
import time
from pathlib import Path

import numpy as np
from ladder_analysis import iqm_ci
from oracle_study import REDUCED, diagnostics, read_rows, report_argv, run_dirs

GRIDS = ("oracle-ladder-code", "oracle-ladder")
"""The ladder at MVR's code calibration (issue 32, the default) and the first ladder (issue 25, as recorded)."""
CODE_REDUCED = {k: v for k, v in REDUCED.items() if k != "mvr.max_epochs"}
"""The code-calibration ladder's settings: the first ladder's, but f's fits not capped at 10 epochs, so MVR's
minimum of 10^4 updates (its code's) acts; the D-paper arm sets the cap itself, as the first ladder ran."""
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


def write_analysis(out: Path, report_dir: Path, records: Path | None) -> str:
    """arms.md, contrasts.md and refits.md (`ladder_analysis`) from the runs under ``out`` and the records."""
    from ladder_analysis import arm_table, contrast_table, merge, refit_table, runs_from_dirs, runs_from_records

    runs = merge(runs_from_dirs(out), runs_from_records(records) if records and records.is_file() else [])
    parts = {"arms.md": arm_table(runs), "contrasts.md": contrast_table(runs), "refits.md": refit_table(runs)}
    for name, text in parts.items():
        (report_dir / name).write_text(text)
    return "\n".join(parts.values())


def groups(out: str) -> dict[tuple[str, str, str], list[Path]]:
    """(task, arm letter, method/variant) -> its seed directories with an eval.csv."""
    g: dict[tuple[str, str, str], list[Path]] = {}
    for task, method, variant, run in run_dirs(out, "eval.csv"):
        g.setdefault((task, arm_name(method, variant), f"{method}/{variant}"), []).append(run)
    return g


def curves(out: str) -> tuple[str, list[dict[str, object]]]:
    """Success against steps per task and arm: IQM over seeds with its 95 % stratified-bootstrap interval; a
    Markdown table and CSV rows."""
    rows: list[dict[str, object]] = []
    lines = ["| task | arm | method/variant | seeds | success at each evaluation (IQM [95 % CI]) | over all evals |",
             "|---|---|---|---|---|---|"]
    for (task, arm, mv), runs in sorted(groups(out).items()):
        evals = [read_rows(r / "eval.csv") for r in runs]
        steps = sorted({int(e["step"]) for ev in evals for e in ev})
        cells = []
        for s in steps:
            vals = [e["success_rate"] for ev in evals for e in ev if int(e["step"]) == s]
            i = iqm_ci(vals)
            rows.append({"task": task, "arm": arm, "run": mv, "step": s, "seeds": len(vals), "success_iqm": i.point,
                         "success_low": i.low, "success_high": i.high})
            cells.append(f"{i.point:.2f} [{i.low:.2f}, {i.high:.2f}]")
        o = iqm_ci([float(np.mean([e["success_rate"] for e in ev])) for ev in evals if ev])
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
        for run in sorted({str(r["run"]) for r in rows if r["task"] == task}):
            rr = [r for r in rows if r["task"] == task and r["run"] == run]
            x = np.array([r["step"] for r in rr], float)
            m = np.array([r["success_iqm"] for r in rr], float)
            lo, hi = (np.array([r[k] for r in rr], float) for k in ("success_low", "success_high"))
            (line,) = ax.plot(x, m, label=f"{rr[0]['arm']} {run}")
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
    from harness.probe.policies import scripted_expert
    from tasks import get_task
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
    p.add_argument("--seeds", default=None, help="run only these seeds (e.g. 0-2)")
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
    if a.measure:
        from oracle_ladder_measure import measure

        text = measure(a.out, [t for t in LADDER_TASKS if not a.tasks or t in a.tasks.split(",")])
        Path(a.report_dir).mkdir(parents=True, exist_ok=True)
        (Path(a.report_dir) / "measurements.md").write_text(text)
        print(text)
        return 0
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
    rc = harness(report)
    out_dir = Path(a.report_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    table, rows = curves(a.out)
    with (out_dir / "curves.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=["task", "arm", "run", "step", "seeds", "success_iqm", "success_low",
                                            "success_high"])
        w.writeheader()
        w.writerows(rows)
    if rows:
        plot_curves(rows, out_dir / "curves.png")
    (out_dir / "curves.md").write_text(table)
    diag = diagnostics(a.out)
    (out_dir / "diagnostics.md").write_text(diag)
    print(table)
    print(diag)
    if code:
        print(write_analysis(Path(a.out), out_dir, Path(ROOT / a.records) if a.records else None))
    print(f"{(time.time() - t0) / 60:.1f} min", file=sys.stderr)
    return rc


if __name__ == "__main__":
    sys.exit(main())
