"""Where the oracle ladder's signal goes: measurements of MVR's reward in finished ladder runs.

For every finished MVR run of the ladder (arms D, E, F), at its last checkpoint, on fixed states of the task —
scripted-expert episodes (they succeed) and uniform-random-action episodes — this measures:

- how f and r_VLM rank states against the oracle's progress (Spearman over all the states);
- ``w * r_VLM`` by task stage (progress bins) beside the sparse reward the agent also gets (1 per success step);
- ``w * r_VLM`` on expert states minus on random states: the shaping's pull towards the task, in sparse-reward
  units; and its spread within an episode;
- from ``updates.csv``: each refit's correlation of f with success and of psi with success, |D_ref| and
  |r_VLM| on fresh episodes, so the speed at which f comes to rank like the oracle is visible per refit.

    .venv/bin/python benchmarks/oracle_ladder_measure.py --out ~/mvr-runs/oracle-ladder \
        --report-dir reports/examples/oracle-ladder                # writes <report-dir>/measurements.md
    .venv/bin/python benchmarks/oracle_ladder.py --measure      # the same, with oracle_ladder.py's folders
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from core.run_format import UPDATES_FILE, read_table
from core.stats import spearman
from reports.study_runs import column, study_runs

STAGES = (0.0, 0.25, 0.5, 0.75, 1.01)
"""Progress bins of the stage table: [0, 0.25), [0.25, 0.5), [0.5, 0.75), [0.75, 1]."""


def episodes_states(task: str, episodes: int, expert: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(states float32[N, 39], episode index int[N], success float[N]) of expert or random episodes."""
    from tasks import get_task
    from tasks.metaworld.expert import scripted_expert

    spec = get_task("cw10", task)
    policy = scripted_expert(task)
    rng = np.random.default_rng(7)
    xs, ids, succ = [], [], []
    for ep in range(episodes):
        env = spec.make_env(2000 + ep)
        obs, _ = env.reset()
        for _ in range(spec.episode_steps):
            a = policy.get_action(obs) if expert else rng.uniform(-1, 1, 4)
            obs, _, _, _, info = env.step(np.clip(a, -1, 1))
            xs.append(obs.astype(np.float32))
            ids.append(ep)
            succ.append(float(info.get("success", 0.0)))
        env.close()
    return np.stack(xs), np.array(ids), np.array(succ)


def measure_run(run: Path, expert: tuple, random: tuple) -> dict[str, object]:
    """The measurements of one finished MVR run (see the module docstring)."""
    from harness.trained import load_trained

    tr = load_trained(run, log=lambda *_: None)
    try:
        m, w = tr.method, float(tr.method.shape.weight)
        ex, ex_ids, ex_succ = expert
        rx = random[0]
        prog_e = np.asarray(tr.task.progress(ex), np.float64)
        prog_r = np.asarray(tr.task.progress(rx), np.float64)
        r_e, r_r = m.reward(ex).astype(np.float64), m.reward(rx).astype(np.float64)
        f_e = np.asarray(m.relevance(ex), np.float64) if hasattr(m, "relevance") else r_e
        f_r = np.asarray(m.relevance(rx), np.float64) if hasattr(m, "relevance") else r_r
        allp, allr, allf = np.r_[prog_e, prog_r], np.r_[r_e, r_r], np.r_[f_e, f_r]
        stages = []
        for lo, hi in zip(STAGES[:-1], STAGES[1:], strict=True):
            sel = (allp >= lo) & (allp < hi)
            stages.append(float(w * allr[sel].mean()) if sel.any() else float("nan"))
        within = [float(w * (r_e[ex_ids == i].max() - r_e[ex_ids == i].min())) for i in np.unique(ex_ids)]
        up = read_table(run / UPDATES_FILE)
        return {
            "run": "/".join(run.parts[run.parts.index("cw10") + 1:]), "step": tr.step, "w": w,
            "spearman_f_progress": spearman(allf, allp), "spearman_r_progress": spearman(allr, allp),
            "w_r_expert": float(w * r_e.mean()), "w_r_random": float(w * r_r.mean()),
            "w_r_success_states": float(w * r_e[ex_succ > 0].mean()) if (ex_succ > 0).any() else float("nan"),
            "w_r_range_in_expert_episode": float(np.mean(within)), "stages": stages,
            "refits": [(int(r["step"]), r.get("corr_f_success", float("nan")), r.get("corr_psi_success", float("nan")),
                        r.get("reference_size", float("nan")), r.get("fresh_abs_r_vlm", float("nan"))) for r in up
                       if "corr_f_success" in r or "reference_size" in r],
        }
    finally:
        tr.close()


def entropy_coefficients(out: str, tasks: list[str]) -> str:
    """The final entropy coefficient alpha of every finished run's agent, by arm: the scale of the entropy bonus
    (about alpha * |target entropy| = 4 alpha a step) the shaping has to stand out against."""
    from harness.trained import load_trained

    by_arm: dict[tuple[str, str], list[float]] = {}
    for run in study_runs(out, finished=True):
        if run.task not in tasks:
            continue
        tr = load_trained(run.path, log=lambda *_: None)
        try:
            st = getattr(tr.agent, "ent_coef_state", None)
            if st is not None:
                key = (run.task, f"{run.method}/{column(run)}")
                by_arm.setdefault(key, []).append(float(st.apply_fn({"params": st.params})))
        finally:
            tr.close()
    lines = ["| task | method/variant | runs | alpha (mean) | alpha (min - max) |", "|---|---|---|---|---|"]
    for (task, arm), a in sorted(by_arm.items()):
        lines.append(f"| {task} | {arm} | {len(a)} | {np.mean(a):.4f} | {min(a):.4f} - {max(a):.4f} |")
    return "\n".join(lines) + "\n"


def measure(out: str, tasks: list[str], episodes: int = 5) -> str:
    """The measurements table of every finished MVR run under ``out`` (Markdown)."""
    lines = ["| run | ckpt step | w | Spearman f~progress | Spearman r_VLM~progress | w·r_VLM expert | "
             "w·r_VLM random | w·r_VLM on success states | w·r_VLM range within an expert episode | "
             "w·r_VLM by progress stage [0,.25) [.25,.5) [.5,.75) [.75,1] |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    refit_lines = ["| run | refit step | corr(f, success) | corr(psi, success) | |D_ref| | fresh |r_VLM| |",
                   "|---|---|---|---|---|---|"]

    def f(x: object) -> str:
        return f"{x:.3f}" if isinstance(x, float) and np.isfinite(x) else ("–" if isinstance(x, float) else str(x))

    for task in tasks:
        runs = [r.path for r in study_runs(out, finished=True) if r.task == task and r.method == "mvr"]
        if not runs:
            continue
        expert = episodes_states(task, episodes, expert=True)
        random = episodes_states(task, episodes, expert=False)
        for run in runs:
            r = measure_run(run, expert, random)
            stages = " ".join(f(s) for s in r["stages"])  # type: ignore[union-attr]
            lines.append(f"| {r['run']} | {r['step']} | {f(r['w'])} | {f(r['spearman_f_progress'])} | "
                         f"{f(r['spearman_r_progress'])} | {f(r['w_r_expert'])} | {f(r['w_r_random'])} | "
                         f"{f(r['w_r_success_states'])} | {f(r['w_r_range_in_expert_episode'])} | {stages} |")
            for step, cf, cp, size, fresh in r["refits"]:  # type: ignore[union-attr]
                refit_lines.append(f"| {r['run']} | {step} | {f(cf)} | {f(cp)} | {f(size)} | {f(fresh)} |")
    return ("Expert and random states: " + f"{episodes} episodes each (seeds 2000+), 500 steps.\n\n"
            + "\n".join(lines) + "\n\nPer refit (updates.csv):\n\n" + "\n".join(refit_lines)
            + "\n\nEntropy coefficient of the final agents:\n\n" + entropy_coefficients(out, tasks))


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", required=True, help="the ladder's run directories")
    p.add_argument("--report-dir", required=True, help="where measurements.md goes")
    p.add_argument("--tasks", default="window-close,handle-press-side", help="ladder tasks (comma list)")
    a = p.parse_args()
    text = measure(a.out, a.tasks.split(","))
    Path(a.report_dir).mkdir(parents=True, exist_ok=True)
    (Path(a.report_dir) / "measurements.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
