"""Reports on early runs: ``--metric return|success`` on any suite, marks for cells with fewer seeds than asked
and for runs whose VLM reward never acted (summary.json's no_op), in Markdown, LaTeX, CSV and figure legends."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from core.run_format import SUMMARY_NO_OP
from reports import Catalog, ReportCheckError, build_report, check_runs, load_runs
from reports.grouping import group_runs
from reports.suite_figures import curve_legend
from tests.reports.test_report import make_run

NO_OP = "mvr never filmed an episode: no episode finished in 1504 steps"


def _rows(path: Path) -> list[dict[str, str]]:
    return list(csv.DictReader(path.open()))


def _set_no_op(run_dir: Path, reason: str | None) -> None:
    """Record in a run's summary.json what the runtime writes for a VLM reward that never acted."""
    summary = json.loads((run_dir / "summary.json").read_text())
    summary[SUMMARY_NO_OP] = reason
    (run_dir / "summary.json").write_text(json.dumps(summary))


@pytest.fixture
def cw10_runs(tmp_path: Path) -> Path:
    """window-close: MVR returns 1200/900/600 with successes 1/0/0, TQC returns 300/400/500 and no success."""
    root = tmp_path / "runs"
    for seed in range(3):
        make_run(root, "cw10", "window-close", "mvr", seed, [1200.0, 900.0, 600.0][seed], success=[1, 0, 0][seed])
        make_run(root, "cw10", "window-close", "task-only", seed, [300.0, 400.0, 500.0][seed])
    return root


def test_metric_return_scores_a_success_suite_on_returns(cw10_runs: Path, tmp_path: Path) -> None:
    auto = build_report(cw10_runs, None, reps=100)
    t = auto.suites["cw10"].table
    assert t.metric == "success"
    assert (t.cells[("window-close", "mvr")].text(), t.cells[("window-close", "task-only")].text()) == (
        "0.33 ± 0.47", "0.00 ± 0.00")
    assert auto.suites["cw10"].aggregates["MVR"]["mean"].point == pytest.approx(1 / 3)
    assert "### Per-task results: success rate" in auto.markdown and "Metric: each task's own." in auto.markdown
    success = build_report(cw10_runs, None, reps=100, metric="success").markdown
    assert success == auto.markdown.replace("Metric: each task's own.", "Metric: success rate on every task.")

    out = tmp_path / "out"
    res = build_report(cw10_runs, out, formats=("md", "latex", "csv", "png"), reps=100, metric="return")
    rep = res.suites["cw10"]
    assert rep.table.metric == "return"
    mvr, tqc = rep.table.cells[("window-close", "mvr")], rep.table.cells[("window-close", "task-only")]
    assert (mvr.text(), tqc.text(), mvr.bold, tqc.bold) == ("900.00 ± 244.95", "400.00 ± 81.65", True, False)
    assert "| window-close | **900.00 ± 244.95** | 400.00 ± 81.65 |" in res.markdown
    assert "### Per-task results: episode return" in res.markdown
    assert "Mean ± std (ddof=0) over seeds of each run's final episode return at the last evaluation." in res.markdown
    assert "Metric: episode return on every task." in res.markdown
    # CW10 records no max_return: returns cannot be normalised, so no aggregates, and the report says why
    assert rep.aggregates == {} and rep.aggregate_table is None
    assert ("No aggregates: no cw10 task's episode return can be normalised as return / max_return (their runs' "
            "meta.json records no max_return).") in res.markdown
    assert r"window-close & $\mathbf{900.00 \pm 244.95}$ & $400.00 \pm 81.65$ \\" in (
        out / "cw10_results.tex").read_text()
    rows = _rows(out / "cw10_results.csv")
    assert [(r["column"], float(r["mean"]), r["metric"]) for r in rows if r["row"] == "task"] == [
        ("mvr", 900.0, "return"), ("task-only", 400.0, "return")]
    runs = {(r["method"], r["seed"]): r for r in _rows(out / "runs.csv")}
    assert (runs[("mvr", "0")]["score"], runs[("mvr", "0")]["metric"]) == ("1200.0", "return")
    longs = [r for r in _rows(out / "long_table.csv") if r["method"] == "mvr" and r["seed"] == "0"]
    assert [(r["step"], r["score"], r["metric"]) for r in longs] == [("500", "600.0", "return"),
                                                                    ("1000", "1200.0", "return")]
    assert (out / "cw10_curves.png").stat().st_size > 0


def test_metric_return_normalises_by_a_recorded_max_return(tmp_path: Path) -> None:
    root = tmp_path / "runs"
    for seed in range(2):
        make_run(root, "cw10", "push", "mvr", seed, [1000.0, 2000.0][seed], task_facts={"max_return": 5000.0})
    rep = build_report(root, None, reps=100, metric="return").suites["cw10"]
    assert rep.aggregates["MVR"]["mean"].point == pytest.approx(0.3)  # (0.2 + 0.4) / 2
    assert rep.aggregate_table.caption == "cw10: aggregate normalised scores (return / max_return)"


def test_metric_success_needs_a_success_flag(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from harness.cli import main

    root = tmp_path / "runs"
    for task in ("walk", "run"):
        make_run(root, "humanoid", task, "mvr", 0, 800.0)
    message = ("metric 'success' needs a success flag, and humanoid/run, humanoid/walk have none (meta.json "
               "records metric 'return'); valid for them: auto, return")
    with pytest.raises(ValueError) as err:
        build_report(root, None, metric="success")
    assert str(err.value) == message
    with pytest.raises(ValueError, match="unknown metric 'returns'; valid: auto, return, success"):
        build_report(root, None, metric="returns")
    assert main(["report", str(root), "--metric", "success"]) == 2
    assert capsys.readouterr().err == f"harness report: error: {message}\n"
    assert main(["report", str(root), "--metric", "return"]) == 0
    assert "| Walk | **800.00 ± 0.00** ✓ | 700 / 1000 |" in capsys.readouterr().out


@pytest.fixture
def short_runs(tmp_path: Path) -> Path:
    """walk: MVR seeds 0-2 (900/800/700), TQC seeds 0-1 (600/650); run: MVR 300 x3, TQC 400/500/600; the
    ablation mvr/w-o-reg: walk seeds 0-1 (400), run seeds 0-2 (300/360/420)."""
    root = tmp_path / "runs"
    finals = {("walk", "mvr"): [900, 800, 700], ("walk", "task-only"): [600, 650],
              ("run", "mvr"): [300, 300, 300], ("run", "task-only"): [400, 500, 600]}
    for (task, method), values in finals.items():
        for seed, f in enumerate(values):
            make_run(root, "humanoid", task, method, seed, f)
    for seed in range(3):
        if seed < 2:
            make_run(root, "humanoid", "walk", "mvr", seed, 400.0, variant="w-o-reg")
        make_run(root, "humanoid", "run", "mvr", seed, [300, 360, 420][seed], variant="w-o-reg")
    return root


def test_a_cell_with_fewer_seeds_than_its_peers_is_marked_everywhere(short_runs: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    res = build_report(short_runs, out, formats=("md", "latex", "csv", "png"), reps=100)
    assert res.problems == []  # without --min-seeds the check does not fail on it
    assert build_report(short_runs, None, check=True, reps=100).problems == []
    t = res.suites["humanoid"].table
    walk = t.cells[("walk", "task-only")]
    assert (walk.n_seeds, walk.seeds_expected, walk.few_seeds, walk.flags) == (2, 3, True, "‡")
    assert [c.flags for k, c in t.cells.items() if k != ("walk", "task-only")] == ["", "", ""]
    legend = "‡ 2 of 3 seeds: Walk / TQC (3: the most seeds a cell here has)."
    assert t.mark_notes == [legend]
    assert "| Walk | **800.00 ± 81.65** ✓ | 625.00 ± 25.00 ‡ | 700 / 1000 |" in res.markdown
    assert f"\n- {legend}\n" in res.markdown
    assert "| TQC ‡ | 5 | 2/2 |" in res.markdown  # the aggregates pool the marked cell
    assert "- ‡: a cell behind the number is marked so in the per-task results." in res.markdown
    agg = (out / "humanoid_aggregates.tex").read_text()
    assert r"TQC $^\ddagger$ & 5 & 2/2 &" in agg
    assert (r"\multicolumn{6}{l}{\footnotesize $^\ddagger$: a cell behind the number is marked so in the per-task "
            r"results.} \\") in agg
    # the variants table counts its own cells; the ablation ratio carries the marks of the cells it divides
    variants = res.suites["humanoid"].variants
    assert variants.mark_notes == ["‡ 2 of 3 seeds: Walk / MVR (w-o-reg) (3: the most seeds a cell here has)."]
    assert "| Walk | 0.50 ± 0.00 ‡ |" in res.markdown and "| Run | 1.20 ± 0.16 |" in res.markdown
    assert "- ‡: a cell behind the number is marked so in the variants table." in res.markdown
    tex = (out / "humanoid_results.tex").read_text()
    assert r"Walk & $\mathbf{800.00 \pm 81.65}$~\cmark & $625.00 \pm 25.00^{\ddagger}$ & 700 / 1000 \\" in tex
    assert ("\\bottomrule\n\\multicolumn{4}{l}{\\footnotesize $^\\ddagger$ 2 of 3 seeds: Walk / TQC (3: the most "
            "seeds a cell here has).} \\\\\n\\end{tabular}") in tex
    rows = {(r["task"], r["column"]): r for r in _rows(out / "humanoid_results.csv") if r["row"] == "task"}
    assert [(rows[k]["n_seeds"], rows[k]["n_seeds_expected"], rows[k]["fewer_seeds"]) for k in
            [("walk", "mvr"), ("walk", "task-only"), ("run", "task-only")]] == [("3", "3", "0"), ("2", "3", "1"),
                                                                              ("3", "3", "0")]
    cells = group_runs(load_runs(short_runs))["humanoid"]
    _, labels, footnotes = curve_legend(res.suites["humanoid"], cells, _catalog(short_runs), None)
    assert (labels, footnotes) == ({"mvr": "MVR", "task-only": "TQC ‡"}, [legend])
    assert (out / "humanoid_curves.png").stat().st_size > 0


def _catalog(root: Path) -> Catalog:
    """The catalog build_report makes of ``root``'s runs (default metric)."""
    return Catalog.from_runs(load_runs(root))


def test_min_seeds_sets_the_seeds_asked_for(short_runs: Path) -> None:
    res = build_report(short_runs, None, min_seeds=4, reps=100)
    t = res.suites["humanoid"].table
    assert {k: (c.n_seeds, c.seeds_expected) for k, c in t.cells.items()} == {
        ("walk", "mvr"): (3, 4), ("walk", "task-only"): (2, 4), ("run", "mvr"): (3, 4), ("run", "task-only"): (3, 4)}
    assert t.mark_notes == ["‡ 2 of 4 seeds: Walk / TQC; 3 of 4 seeds: Walk / MVR, Run / MVR, Run / TQC "
                            "(4: asked for)."]
    assert "| Run | 300.00 ± 0.00 ‡ | **500.00 ± 81.65** ‡ | 700 / 1000 |" in res.markdown
    with pytest.raises(ReportCheckError, match=r"humanoid/walk/task-only: 2 seed\(s\) \(0, 1\), fewer than the 4"):
        build_report(short_runs, None, check=True, min_seeds=4)


@pytest.fixture
def no_op_runs(cw10_runs: Path) -> Path:
    """cw10_runs with MVR seeds 0 and 2 recording that their VLM reward never acted (seed 1: null, a normal run)."""
    for seed, reason in ((0, NO_OP), (1, None), (2, NO_OP)):
        _set_no_op(cw10_runs / "cw10" / "window-close" / "mvr" / f"seed{seed}", reason)
    return cw10_runs


def test_check_flags_cells_with_no_op_runs(no_op_runs: Path) -> None:
    problem = f"cw10/window-close/mvr: the VLM reward never acted in 2 of 3 run(s) (seeds 0, 2: {NO_OP})"
    assert check_runs(no_op_runs) == [problem]
    with pytest.raises(ReportCheckError) as err:
        build_report(no_op_runs, None, check=True)
    assert err.value.problems == [problem]
    assert [r.no_op for r in load_runs(no_op_runs) if r.method == "mvr"] == [NO_OP, None, NO_OP]
    _set_no_op(no_op_runs / "cw10" / "window-close" / "mvr" / "seed1", "mvr never fitted f: 0 labelled episodes")
    assert check_runs(no_op_runs) == [f"cw10/window-close/mvr: the VLM reward never acted in 3 of 3 run(s) (seeds 0, "
                                      f"2: {NO_OP}; seed 1: mvr never fitted f: 0 labelled episodes)"]


def test_no_op_cells_are_marked_in_every_output(no_op_runs: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    res = build_report(no_op_runs, out, formats=("md", "latex", "csv", "png"), reps=100)
    assert res.problems == [f"cw10/window-close/mvr: the VLM reward never acted in 2 of 3 run(s) (seeds 0, 2: {NO_OP})"]
    t = res.suites["cw10"].table
    cell = t.cells[("window-close", "mvr")]
    assert (cell.no_ops, cell.no_op_reason, cell.flags) == (2, NO_OP, "§")
    legend = f"§ VLM reward never acted in 2 of 3 runs of window-close / MVR ({NO_OP})."
    assert t.mark_notes == [legend]
    assert "| window-close | **0.33 ± 0.47** § | 0.00 ± 0.00 |" in res.markdown and f"- {legend}" in res.markdown
    tex = (out / "cw10_results.tex").read_text()
    assert r"window-close & $\mathbf{0.33 \pm 0.47}^{\S}$ & $0.00 \pm 0.00$ \\" in tex
    assert (r"\multicolumn{3}{l}{\footnotesize \S{} VLM reward never acted in 2 of 3 runs of window-close / MVR "
            r"(mvr never filmed an episode: no episode finished in 1504 steps).} \\") in tex
    rows = {r["column"]: r for r in _rows(out / "cw10_results.csv") if r["row"] == "task"}
    assert (rows["mvr"]["no_op_runs"], rows["mvr"]["no_op_reason"]) == ("2", NO_OP)
    assert (rows["task-only"]["no_op_runs"], rows["task-only"]["no_op_reason"]) == ("0", "")
    runs = {(r["method"], r["seed"]): r["no_op"] for r in _rows(out / "runs.csv")}
    assert (runs[("mvr", "0")], runs[("mvr", "1")], runs[("task-only", "0")]) == (NO_OP, "", "")
    cells = group_runs(load_runs(no_op_runs))["cw10"]
    _, labels, footnotes = curve_legend(res.suites["cw10"], cells, _catalog(no_op_runs), None)
    assert (labels, footnotes) == ({"mvr": "MVR §", "task-only": "TQC"}, [legend])
