"""reports: loading fake run directories, scores, tables, aggregates, ablations, checks and written files."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import pytest

from reports import (
    Catalog,
    MetaError,
    ReportCheckError,
    build_report,
    check_runs,
    load_runs,
    long_table,
    run_score,
)

HB_ENV = "humanoid h1 (harness tasks v0)"
MW_ENV = "metaworld 3.1.1 (v3 envs, reward v2)"

# Task facts as the harness writes them into meta.json's "task" entry (test data: reports import no tasks).
HUMANOID_TASKS = ("walk", "run", "stair", "slide", "stand", "sit_simple", "sit_hard", "balance_simple", "balance_hard")
HUMANOID_BARS = {"walk": 700.0, "run": 700.0, "stair": 700.0, "slide": 700.0, "stand": 800.0, "sit_simple": 750.0,
                 "sit_hard": 750.0, "balance_simple": 800.0, "balance_hard": 800.0}
CW10_TASKS = ("hammer", "push-wall", "faucet-close", "push-back", "stick-pull", "handle-press-side", "push",
              "shelf-place", "window-close", "peg-unplug-side")
# (title, order) as meta.json's "method" entry records them; in the paper's column order (MVR first)
METHOD_FACTS = {"mvr": ("MVR", 0), "task-only": ("TQC", 1), "vlm-rm": ("VLM-RM", 2), "roboclip": ("RoboCLIP", 3),
                "furl": ("FuRL", 4)}


def task_entry(suite: str, task: str, env_version: str, **override: object) -> dict[str, object]:
    """meta.json's "task" entry for a humanoid or cw10 task."""
    if suite == "humanoid":
        entry = {"title": "_".join(p[:1].upper() + p[1:] for p in task.split("_")), "domain": "humanoid",
                 "group": "dynamic" if HUMANOID_TASKS.index(task) < 4 else "static", "suite_tasks": HUMANOID_TASKS,
                 "metric": "return", "max_return": 1000.0, "success_bar": HUMANOID_BARS[task]}
    else:
        entry = {"title": task, "domain": "metaworld", "group": None, "suite_tasks": CW10_TASKS, "metric": "success",
                 "max_return": None, "success_bar": None}
    order = entry["suite_tasks"].index(task)  # type: ignore[union-attr]
    return {"suite": suite, "name": task, "key": f"{suite}/{task}", "order": order, **entry,
            "paper_budget": 10_000_000 if suite == "humanoid" else 1_000_000, "episode_steps": 1000,
            "env_version": env_version, **override}


def method_entry(method: str, variant: str | None, label: str | None = None) -> dict[str, object]:
    """meta.json's "method" entry."""
    title, order = METHOD_FACTS.get(method, (method, 99))
    column = variant if not label else f"{variant or 'default'}+{label}"
    return {"name": method, "title": title, "order": order, "variant": variant, "label": label, "column": column}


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
    label: str | None = None,
    task_facts: dict[str, object] | None = None,
    method_facts: dict[str, object] | None = None,
) -> Path:
    """A run directory as the training loop writes it; eval.csv ramps up to ``final`` at ``steps``."""
    entry = {**method_entry(method, variant, label), **(method_facts or {})}
    d = root / suite / task / method / (entry["column"] or "") / f"seed{seed}"
    d.mkdir(parents=True)
    cfg = {"suite": suite, "task": task, "method": method, "variant": variant, "label": label, "seed": seed,
           "steps": steps, "budget": budget, "agent": {"name": agent}, "backbone": None, "extra": {"ignored": True}}
    (d / "config.json").write_text(json.dumps(cfg))
    env = env_version or (HB_ENV if suite == "humanoid" else MW_ENV)
    meta = {"schema": 2, "git_commit": "abc123", "versions": {"python": "3.11", "mujoco": "3.2"}, "env_version": env,
            "task": task_entry(suite, task, env, **(task_facts or {})), "method": entry, "machine": "test"}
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
    rows = long_table(runs)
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
    res = build_report(humanoid_runs, out, formats=("md", "latex", "csv", "png"), reps=500)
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
    res = build_report(root, None, with_references="paper", min_seeds=5, reps=200)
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
        build_report(humanoid_runs, None, check=True, min_seeds=4)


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
    res = build_report(root, None, reps=100)  # without check: listed, not raised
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
    res = build_report(root, None, at_step=600, reps=100)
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
    (bad / "config.json").unlink()
    bad.rmdir()
    catalog = Catalog.from_runs(load_runs(root))
    with pytest.raises(KeyError, match="no task facts for cw10/pushh: no run of it here; tasks with runs: cw10/push"):
        catalog.info("cw10", "pushh")


def test_task_facts_come_from_meta_json(tmp_path: Path) -> None:
    """Bars, maxima, titles, groups and the suite's task order are the ones each run's meta.json recorded."""
    root = tmp_path / "runs"
    make_run(root, "humanoid", "walk", "mvr", 0, 680.0, task_facts={"success_bar": 650.0, "max_return": 800.0})
    make_run(root, "humanoid", "stand", "mvr", 0, 680.0, task_facts={"title": "Standing"})
    catalog = Catalog.from_runs(load_runs(root))
    assert catalog.info("humanoid", "walk") == {"metric": "return", "max_return": 800.0, "success_bar": 650.0}
    res = build_report(root, None, formats=("md", "latex"), reps=100)
    t = res.suites["humanoid"].table
    assert t.tasks == ["walk", "stand"] and t.groups == [["walk"], ["stand"]]  # dynamic, then static
    assert t.cells[("walk", "mvr")].mark and not t.cells[("stand", "mvr")].mark  # 680 >= 650, < 800
    assert "| Walk | **680.00 ± 0.00** ✓ | 650 / 800 |" in res.markdown
    assert "| Standing | **680.00 ± 0.00** | 800 / 1000 |" in res.markdown
    assert res.suites["humanoid"].aggregates["MVR"]["mean"].point == pytest.approx((680 / 800 + 680 / 1000) / 2)
    # runs of one task that disagree on its facts are a check problem
    make_run(root, "humanoid", "walk", "mvr", 1, 680.0)
    (problem,) = check_runs(root)
    assert problem.startswith("humanoid/walk: runs record different task facts: metric return, max_return 800.0, "
                              "success_bar 650.0 (")


def test_method_titles_and_column_order_come_from_meta_json(tmp_path: Path) -> None:
    root = tmp_path / "runs"
    for method, title, order in (("mvr", "MVR!", 5), ("toy", "Toy", 1), ("task-only", "TQC", 3)):
        make_run(root, "cw10", "push", method, 0, 1.0, method_facts={"title": title, "order": order})
    make_run(root, "cw10", "push", "task-only", 0, 1.0, agent="sac", variant=None, label="agent=sac",
             method_facts={"title": "TQC", "order": 3})
    make_run(root, "cw10", "push", "mvr", 0, 1.0, variant="views-2", label="w=0.5",
             method_facts={"title": "MVR!", "order": 5})
    t = build_report(root, None, reps=100).suites["cw10"]
    assert [c.key for c in t.table.columns] == ["toy", "task-only", "mvr"]
    assert [c.title for c in t.table.columns] == ["Toy", "TQC", "MVR!"]
    assert [(c.key, c.title) for c in t.variants.columns] == [
        ("task-only", "TQC"), ("mvr", "MVR!"),
        ("task-only/default+agent=sac", "SAC (default+agent=sac)"),  # a method titled TQC, trained with SAC
        ("mvr/views-2+w=0.5", "MVR! (views-2+w=0.5)")]


def test_runs_without_task_facts_fail_clearly(tmp_path: Path) -> None:
    root = tmp_path / "runs"
    d = make_run(root, "cw10", "push", "mvr", 0, 1.0)
    meta = json.loads((d / "meta.json").read_text())
    del meta["task"]
    (d / "meta.json").write_text(json.dumps(meta))
    with pytest.raises(MetaError, match=r"meta.json: no 'task' entry \(written before meta schema 2.*"
                                         f"python -m harness.migrate {root}`") as err:
        build_report(root, None)
    assert str(d) in str(err.value) and "\n" not in str(err.value)
    (d / "meta.json").unlink()
    with pytest.raises(MetaError, match=f"{d}: no meta.json, so no task facts"):
        load_runs(root)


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


# ------------------------------------------------------------------ reports stand on core only

REPORTS = Path(__file__).resolve().parents[2] / "reports"
_BLOCKER = """
import sys
from importlib.abc import MetaPathFinder

class Block(MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("tasks", "methods", "harness"):
            raise ImportError(f"reports imported {name}")
        return None

sys.meta_path.insert(0, Block())
from pathlib import Path
from reports import build_report, check_runs

root, out = Path(sys.argv[1]), Path(sys.argv[2])
res = build_report(root, out, formats=("md", "latex", "csv", "png"), with_references="all", reps=50)
assert check_runs(root, min_seeds=1) == [], check_runs(root, min_seeds=1)
leaked = sorted(m for m in sys.modules if m.split(".")[0] in ("tasks", "methods", "harness"))
assert not leaked, leaked
print("ok", res.runs, len(res.paths))
"""


def test_reports_work_with_tasks_methods_and_harness_unimportable(humanoid_runs: Path, tmp_path: Path) -> None:
    """A fresh interpreter that cannot import tasks, methods or harness still builds a full report from runs."""
    import subprocess
    import sys

    make_run(humanoid_runs, "cw10", "push", "mvr", 0, 1.0, success=1.0)
    proc = subprocess.run([sys.executable, "-c", _BLOCKER, str(humanoid_runs), str(tmp_path / "out")],
                          capture_output=True, text=True, timeout=300, cwd=REPORTS.parent)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("ok 19 "), proc.stdout


def _imports(path: Path) -> list[str]:
    """Every module a file imports, at any depth (inside functions too); ``from a import b`` counts as ``a``."""
    import ast

    tree = ast.parse(path.read_text(encoding="utf-8"))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, f"{path}: relative import"
            out.append(node.module or "")
    return out


def test_reports_import_only_stdlib_numpy_matplotlib_core_and_have_no_file_cycle() -> None:
    import sys

    files = {".".join(p.relative_to(REPORTS.parent).with_suffix("").parts).removesuffix(".__init__"): p
             for p in REPORTS.rglob("*.py")}
    allowed = {"numpy", "matplotlib", "core", "reports", "__future__"}
    edges: dict[str, set[str]] = {}
    for mod, path in files.items():
        for name in _imports(path):
            top = name.split(".")[0]
            assert top in allowed or top in sys.stdlib_module_names, f"{path} imports {name}"
            if top == "reports":
                edges.setdefault(mod, set()).add(name)
    # no cycle between files (``from reports import x`` is an edge to reports/__init__.py)
    state: dict[str, int] = {}

    def visit(mod: str, trail: list[str]) -> None:
        if state.get(mod) == 1:
            raise AssertionError("import cycle: " + " -> ".join(trail[trail.index(mod):] + [mod]))
        if state.get(mod) == 2:
            return
        state[mod] = 1
        for dep in sorted(edges.get(mod, ())):
            visit(dep, trail + [mod])
        state[mod] = 2

    for mod in files:
        visit(mod, [])


def test_random_success_normalisation_by_hand(humanoid_runs: Path, tmp_path: Path, monkeypatch) -> None:
    from reports import normalisation

    table = tmp_path / "random.json"
    table.write_text(json.dumps({"tasks": {"humanoid/walk": {"mean": 100.0}, "humanoid/run": {"mean": 50.0}}}))
    monkeypatch.setattr("reports.catalog.random_return", lambda s, t: normalisation.random_return(s, t, table))
    res = build_report(humanoid_runs, tmp_path / "out", formats=("md", "csv"), reps=200,
                       normalisation="random-success")
    # walk (bar 700): (R - 100) / 600; run (bar 700): (R - 50) / 650
    mvr = [(900 - 100) / 600, (800 - 100) / 600, (700 - 100) / 600] + [(300 - 50) / 650] * 3
    agg = res.suites["humanoid"].aggregates["MVR"]
    assert agg["mean"].point == pytest.approx((sum(mvr[:3]) / 3 + mvr[3]) / 2)
    # the optimality gap's threshold is the success bar (score 1): walk's seeds all pass it, run's miss by 1 - 250/650
    assert agg["optimality_gap"].point == pytest.approx((0.0 + (1 - 250 / 650)) / 2)
    assert "(return - random return) / (success bar - random return)" in res.markdown
    assert "gamma = 1: the success bar" in res.markdown
    runs_rows = list(csv.DictReader((tmp_path / "out" / "runs.csv").open()))
    walk0 = next(r for r in runs_rows if r["task"] == "walk" and r["method"] == "mvr" and r["seed"] == "0"
                 and not r["variant"])
    assert float(walk0["normalised"]) == pytest.approx(800 / 600)
    with pytest.raises(ValueError, match="unknown normalisation 'z-score'; valid: max-return, random-success"):
        build_report(humanoid_runs, None, normalisation="z-score")


def test_the_measured_random_returns_cover_the_humanoid_suite() -> None:
    from reports.normalisation import random_return, random_returns

    data = random_returns()
    assert data["command"].startswith("python -m harness.random_returns")
    for task in HUMANOID_TASKS:
        r = random_return("humanoid", task)
        assert r is not None and 0.0 < r < 100.0, task  # a random policy falls within ~50 steps
