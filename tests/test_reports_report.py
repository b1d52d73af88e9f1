"""reports: loading fake run directories, scores, tables, aggregates, ablations, checks and written files."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import pytest

from reports import (
    ReportCheckError,
    build_report,
    builtin_task_info,
    check_runs,
    load_runs,
    long_table,
    run_score,
)

HB_ENV = "humanoid h1 (harness tasks v0)"
MW_ENV = "metaworld 3.1.1 (v3 envs, reward v2)"


def make_run(
    root: Path,
    suite: str,
    task: str,
    method: str,
    seed: int,
    final: float,
    *,
    success: float = 0.0,
    variant: str | None = None,
    steps: int = 1000,
    budget: str = "paper",
    env_version: str | None = None,
    complete: bool = True,
    agent: str = "tqc",
    evals: list[tuple[int, float, float]] | None = None,
) -> Path:
    """A run directory as the training loop writes it; eval.csv ramps up to ``final`` at ``steps``."""
    d = root / suite / task / method / (variant or "") / f"seed{seed}"
    d.mkdir(parents=True)
    cfg = {"suite": suite, "task": task, "method": method, "variant": variant, "seed": seed, "steps": steps,
           "budget": budget, "agent": {"name": agent}, "backbone": None, "extra": {"ignored": True}}
    (d / "config.json").write_text(json.dumps(cfg))
    env = env_version or (HB_ENV if suite == "humanoid" else MW_ENV)
    meta = {"git_commit": "abc123", "versions": {"python": "3.11", "mujoco": "3.2"}, "env_version": env,
            "machine": "test"}
    (d / "meta.json").write_text(json.dumps(meta))
    rows = evals if evals is not None else [(steps // 2, final / 2, 0.0), (steps, final, success)]
    lines = ["step,return_mean,return_std,success_rate,episodes,vlm_reward_mean"]
    lines += [f"{s},{r},1.5,{sr},10,0.3" for s, r, sr in rows]
    (d / "eval.csv").write_text("\n".join(lines) + "\n")
    if complete:
        summary = {"complete": True, "steps": steps, "final": {"return_mean": final, "success_rate": success}}
        (d / "summary.json").write_text(json.dumps(summary))
    return d


# walk: MVR 900/800/700 (800 ± 81.65, reaches 700), TQC 600/650/700 (650 ± 40.82)
# run:  MVR 300 x3 (300 ± 0), TQC 400/500/600 (500 ± 81.65)
FINALS = {("walk", "mvr"): [900, 800, 700], ("walk", "task-only"): [600, 650, 700],
          ("run", "mvr"): [300, 300, 300], ("run", "task-only"): [400, 500, 600]}


@pytest.fixture
def humanoid_runs(tmp_path: Path) -> Path:
    root = tmp_path / "runs"
    for (task, method), finals in FINALS.items():
        for seed, f in enumerate(finals):
            make_run(root, "humanoid", task, method, seed, f)
    for seed in range(3):  # an ablation at half MVR's walk score and at 1.2x its run score
        make_run(root, "humanoid", "walk", "mvr", seed, 400.0, variant="w-o-reg")
        make_run(root, "humanoid", "run", "mvr", seed, [300, 360, 420][seed], variant="w-o-reg")
    return root


def test_load_runs_and_long_table(humanoid_runs: Path) -> None:
    runs = load_runs(humanoid_runs)
    assert len(runs) == 18
    r = next(r for r in runs if r.label == "mvr/w-o-reg" and r.task == "walk" and r.seed == 1)
    assert (r.suite, r.method, r.variant, r.agent, r.budget, r.steps) == ("humanoid", "mvr", "w-o-reg", "tqc",
                                                                           "paper", 1000)
    assert r.env_version == HB_ENV and r.complete and [e.step for e in r.evals] == [500, 1000]
    (r.path / "checkpoints").mkdir()
    (r.path / "checkpoints" / "config.json").write_text("{}")  # inside a run: not a run of its own
    assert len(load_runs(humanoid_runs)) == 18
    rows = long_table(runs, builtin_task_info)
    assert len(rows) == 36
    row = next(x for x in rows if x["task"] == "walk" and x["label"] == "mvr" and x["seed"] == 0 and x["step"] == 1000)
    assert (row["score"], row["normalised"], row["return_std"], row["episodes"]) == (900.0, 0.9, 1.5, 10)


def test_run_score_last_row_at_step_and_summary(tmp_path: Path) -> None:
    d = make_run(tmp_path, "cw10", "push", "mvr", 0, 5.0, evals=[(100, 1.0, 0.0), (200, 2.0, 0.5), (300, 3.0, 1.0)])
    (run,) = load_runs(tmp_path)
    assert run_score(run).step == 300 and run_score(run).success_rate == 1.0  # last eval row, not the summary
    assert run_score(run, at_step=250).step == 200 and run_score(run, at_step=250).return_mean == 2.0
    assert run_score(run, at_step=50) is None
    (d / "eval.csv").write_text("step,return_mean,return_std,success_rate,episodes\n")
    (run,) = load_runs(tmp_path)
    s = run_score(run)
    assert (s.step, s.return_mean, s.success_rate) == (1000, 5.0, 0.0)  # falls back to summary.json's final


def test_build_report_numbers(humanoid_runs: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    res = build_report(humanoid_runs, out, formats=("md", "latex", "csv", "png"), reps=500,
                       task_info=builtin_task_info)
    assert res.problems == [] and res.runs == 18
    t = res.suites["humanoid"].table
    assert [c.key for c in t.columns] == ["mvr", "task-only"] and [c.title for c in t.columns] == ["MVR", "TQC"]
    assert t.tasks == ["walk", "run"]
    walk = t.cells[("walk", "mvr")]
    assert (walk.mean, round(walk.std, 4), walk.n, walk.seeds) == (800.0, round(math.sqrt(20000 / 3), 4), 3, (0, 1, 2))
    assert walk.bold and walk.mark and not t.cells[("walk", "task-only")].mark
    assert t.cells[("run", "task-only")].bold and not t.cells[("run", "mvr")].bold
    assert t.ranks == {"mvr": 1.5, "task-only": 1.5}
    # aggregates on return / 1000: MVR pooled [.3 .3 .3 .7 .8 .9] -> IQM mean(.3 .3 .7 .8); mean (.8 + .3) / 2
    agg = res.suites["humanoid"].aggregates["MVR"]
    assert agg["iqm"].point == pytest.approx(0.525)
    assert agg["mean"].point == pytest.approx(0.55)
    assert agg["optimality_gap"].point == pytest.approx(0.45)
    assert agg["iqm"].low <= 0.525 <= agg["iqm"].high
    # the ablation normalised by MVR: walk 400 / 800, run 360 / 300
    abl = res.suites["humanoid"].ablation
    assert abl["walk"]["w-o-reg"][0] == pytest.approx(0.5) and abl["run"]["w-o-reg"][0] == pytest.approx(1.2)
    assert res.suites["humanoid"].ablation_table.rows[-1] == ["Mean over tasks", "0.85"]
    # the written files
    names = {p.name for p in res.paths}
    assert {"report.md", "humanoid_results.tex", "humanoid_results.csv", "humanoid_aggregates.csv", "runs.csv",
            "long_table.csv", "humanoid_curves.png", "humanoid_profile.png", "humanoid_aggregates.png",
            "humanoid_ablation.png", "humanoid_variants.tex"} <= names
    assert all(p.is_file() and p.stat().st_size > 0 for p in res.paths)
    md = (out / "report.md").read_text()
    assert md == res.markdown
    assert "| Walk | **800.00 ± 81.65** ✓ | 650.00 ± 40.82 | 700 / 1000 |" in md
    assert "| Average rank | **1.50** | **1.50** | — |" in md
    assert "| MVR | 6 | 2/2 | 0.525 [" in md
    tex = (out / "humanoid_results.tex").read_text()
    assert r"Walk & $\mathbf{800.00 \pm 81.65}$~\cmark & $650.00 \pm 40.82$ & 700 / 1000 \\" in tex
    rows = list(csv.DictReader((out / "humanoid_results.csv").open()))
    walk_row = next(r for r in rows if r["task"] == "walk" and r["column"] == "mvr")
    assert float(walk_row["mean"]) == 800.0 and walk_row["bold"] == "1" and walk_row["reaches_bar"] == "1"
    assert walk_row["seeds"] == "0 1 2" and walk_row["rank"] == "1.0"
    runs_rows = list(csv.DictReader((out / "runs.csv").open()))
    assert len(runs_rows) == 18 and {r["normalised"] for r in runs_rows if r["task"] == "run"} >= {"0.3", "0.6"}


def test_cw10_success_table_and_references(tmp_path: Path) -> None:
    root = tmp_path / "runs"
    for seed, s in enumerate([1, 0, 1, 1, 0]):
        make_run(root, "cw10", "push", "mvr", seed, 10.0, success=s)
        make_run(root, "cw10", "push", "task-only", seed, 10.0, success=[0, 0, 0, 0, 1][seed])
    res = build_report(root, None, with_references="paper", min_seeds=5, reps=200, task_info=builtin_task_info)
    t = res.suites["cw10"].table
    assert t.cells[("push", "mvr")].text() == "0.60 ± 0.49"  # ddof=0 as the paper's 0.60 ± 0.49
    assert t.cells[("push", "task-only")].text() == "0.20 ± 0.40"
    assert not t.show_bar_column and not any(c.mark for c in t.cells.values())
    both = res.suites["cw10"].with_references
    assert both.cells[("push", "paper-table2:roboclip")].text() == "0.30 ± 0.40"
    assert "| push | **0.60 ± 0.49** | 0.20 ± 0.40 | 0.10 ± 0.20 |" in res.markdown
    assert "## References" in res.markdown and res.paths == []


def test_check_passes_and_fails_on_too_few_seeds(humanoid_runs: Path) -> None:
    assert check_runs(humanoid_runs, min_seeds=3) == []
    problems = check_runs(humanoid_runs, min_seeds=4)
    assert "humanoid/walk/mvr: 3 seed(s) (0, 1, 2), fewer than the 4 asked for" in problems
    assert len(problems) == 6  # 4 main cells and 2 ablation cells
    with pytest.raises(ReportCheckError, match="fewer than the 4 asked for"):
        build_report(humanoid_runs, None, check=True, min_seeds=4, task_info=builtin_task_info)


def test_check_missing_cell_and_duplicate_seed(tmp_path: Path) -> None:
    root = tmp_path / "runs"
    make_run(root, "humanoid", "walk", "mvr", 0, 800.0)
    make_run(root, "humanoid", "run", "mvr", 0, 800.0)
    make_run(root, "humanoid", "walk", "task-only", 0, 500.0)
    make_run(root / "copy", "humanoid", "walk", "task-only", 0, 500.0)
    problems = check_runs(root, min_seeds=1)
    assert "humanoid/run/task-only: 0 seed(s), fewer than the 1 asked for" in problems
    assert any(p.startswith("humanoid/walk/task-only: seed(s) 0 appear more than once") for p in problems)


def test_check_mixed_env_versions_budgets_and_incomplete(tmp_path: Path) -> None:
    root = tmp_path / "runs"
    make_run(root, "cw10", "push", "mvr", 0, 1.0, env_version="metaworld 2.0 (v2 envs)")
    make_run(root, "cw10", "push", "mvr", 1, 1.0)
    make_run(root, "cw10", "push", "task-only", 0, 1.0, budget="smoke", steps=200)
    make_run(root, "cw10", "push", "task-only", 1, 1.0)
    make_run(root, "cw10", "hammer", "mvr", 0, 1.0, complete=False)
    problems = check_runs(root)
    assert ("cw10/push/mvr mixes env versions: 'metaworld 2.0 (v2 envs)' (seed 0); "
            f"'{MW_ENV}' (seed 1)") in problems
    assert "cw10/push/task-only mixes budgets: 'smoke, 200 steps' (seed 0); 'paper, 1000 steps' (seed 1)" in problems
    assert "cw10/hammer/mvr seed 0: incomplete (no summary.json); last evaluation at step 1000 of 1000" in problems
    assert len(problems) == 3
    res = build_report(root, None, task_info=builtin_task_info, reps=100)  # without check: listed, not raised
    assert "- cw10/push/mvr mixes env versions" in res.markdown
    assert check_runs(root, at_step=500, suites=["cw10"], tasks=["hammer"]) == []
    assert check_runs(root, at_step=2000, tasks=["hammer"]) == [
        "cw10/hammer/mvr seed 0: evaluated only up to step 1000, below at_step 2000"]


def test_check_env_versions_differ_between_cells(tmp_path: Path) -> None:
    root = tmp_path / "runs"
    make_run(root, "cw10", "push", "mvr", 0, 1.0, env_version="metaworld 2.0 (v2 envs)")
    make_run(root, "cw10", "push", "task-only", 0, 1.0)
    (problem,) = check_runs(root)
    assert problem == (f"suite cw10 mixes env versions across cells: 'metaworld 2.0 (v2 envs)' (push/mvr); "
                       f"'{MW_ENV}' (push/task-only)")


def test_at_step_selects_rows(tmp_path: Path) -> None:
    root = tmp_path / "runs"
    for seed in range(2):
        make_run(root, "humanoid", "stand", "mvr", seed, 900.0, evals=[(500, 100.0 * (seed + 1), 0), (1000, 900, 0)])
    res = build_report(root, None, at_step=600, task_info=builtin_task_info, reps=100)
    cell = res.suites["humanoid"].table.cells[("stand", "mvr")]
    assert (cell.mean, cell.std, cell.step) == (150.0, 50.0, 500)
    assert "at or before step 600" in res.markdown


def test_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="does not exist"):
        load_runs(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="no run directories under .*empty: no config.json found"):
        build_report(tmp_path / "empty", None)
    root = tmp_path / "runs"
    make_run(root, "cw10", "push", "mvr", 0, 1.0)
    with pytest.raises(ValueError, match="unknown report format 'html'; valid: md, latex, csv, png, pdf"):
        build_report(root, tmp_path / "out", formats=("md", "html"))
    with pytest.raises(ValueError, match="unknown reference set 'paperz'; valid: all, humanoidbench"):
        build_report(root, None, with_references="paperz")
    with pytest.raises(ValueError, match="plots .* need an out_dir"):
        build_report(root, None, formats=("png",))
    bad = root / "cw10" / "push" / "mvr" / "seed1"
    bad.mkdir()
    (bad / "config.json").write_text(json.dumps({"suite": "cw10", "task": "push"}))
    with pytest.raises(ValueError, match=r"config.json: missing key\(s\) method, seed, budget"):
        load_runs(root)
    with pytest.raises(KeyError, match="no task facts for cw10 task 'pushh'; valid cw10 tasks: hammer, push-wall"):
        builtin_task_info("cw10", "pushh")


def test_default_task_info_prefers_the_tasks_registry(monkeypatch: pytest.MonkeyPatch) -> None:
    from types import SimpleNamespace

    import reports.load as load

    def fake_get_task(suite: str, task: str) -> SimpleNamespace:
        if task != "walk":
            raise KeyError(task)
        return SimpleNamespace(metric="return", max_return=900.0, success_bar=650.0)

    monkeypatch.setattr(load, "_tasks_get_task", lambda: fake_get_task)
    assert load.default_task_info("humanoid", "walk") == {"metric": "return", "max_return": 900.0,
                                                          "success_bar": 650.0}
    assert load.default_task_info("humanoid", "stand")["success_bar"] == 800.0  # not registered: built-in
    monkeypatch.setattr(load, "_tasks_get_task", lambda: None)  # tasks package not importable
    assert load.default_task_info("cw10", "push") == {"metric": "success", "max_return": None, "success_bar": None}


def test_requested_cells_are_checked_per_suite(tmp_path: Path) -> None:
    root = tmp_path / "runs"
    make_run(root, "cw10", "push", "mvr", 0, 1.0)
    make_run(root, "humanoid", "walk", "mvr", 0, 800.0)
    problems = check_runs(root, min_seeds=1, tasks=["push", "hammer", "walk"], methods=["mvr"])
    assert problems == ["cw10/hammer/mvr: 0 seed(s), fewer than the 1 asked for"]
    assert check_runs(root, methods=["vlm-rm"])[0].startswith("no runs match suites=any, tasks=any")


def test_config_steps_left_to_budget_and_nested_backbone(tmp_path: Path) -> None:
    d = make_run(tmp_path, "cw10", "push", "mvr", 0, 1.0, steps=4000)
    cfg = json.loads((d / "config.json").read_text())
    cfg.update(steps=None, vlm={"backbone": "viclip-l"})
    del cfg["backbone"]
    (d / "config.json").write_text(json.dumps(cfg))
    (run,) = load_runs(tmp_path)
    assert (run.steps, run.backbone) == (4000, "viclip-l")  # steps from summary.json
