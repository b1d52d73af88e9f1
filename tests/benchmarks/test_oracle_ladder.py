"""benchmarks/oracle_ladder.py and reports/ladder.py: finding every arm's runs (the method's own runs too), success
curves (IQM with 95 % bootstrap intervals), the arms, the contrasts, the refit measurements, the recorded runs, and
the sweep command it runs."""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _benchmark(name: str) -> Any:
    """A benchmark script as a module (benchmarks/ is no package: its scripts import each other as siblings)."""
    import importlib

    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        return importlib.import_module(name)
    finally:
        sys.path.remove(str(ROOT / "benchmarks"))


@pytest.fixture(scope="module")
def ladder() -> Any:
    return _benchmark("oracle_ladder")


def _run(root: Path, rel: str, successes: list[float]) -> Path:
    """A run directory as training writes it (`tests.reports.test_report.make_run`), ``method[/variant[+label]]``."""
    from tests.reports.test_report import make_run

    task, method, *rest = rel.split("/")
    column = rest[0] if len(rest) > 1 else None
    variant, _, label = (column or "").partition("+")
    evals = [(10_000 * (i + 1), 0.0, s) for i, s in enumerate(successes)]
    return make_run(root, "cw10", task, method, int(rest[-1].removeprefix("seed")), 0.0, variant=variant or None,
                    label=label or None, evals=evals, steps=10_000 * len(successes))


def test_runs_of_a_method_itself_and_of_its_variants_are_both_found(ladder, tmp_path):
    from reports.study_runs import column, study_runs

    _run(tmp_path, "window-close/task-only/seed0", [0.0, 0.5])        # A: the method itself has no variant folder
    _run(tmp_path, "window-close/task-only/seed1", [1.0, 1.0])
    _run(tmp_path, "window-close/task-only/sparse/seed0", [0.0, 0.0])  # B
    _run(tmp_path, "window-close/oracle/sparse+oracle.weight=1/seed0", [0.2, 0.4])  # C
    _run(tmp_path, "window-close/mvr/sparse+vlm=null/seed0", [0.0, 0.1])  # E
    found = {(r.task, r.method, column(r)) for r in study_runs(tmp_path)}
    assert found == {("window-close", "task-only", "-"), ("window-close", "task-only", "sparse"),
                     ("window-close", "oracle", "sparse+oracle.weight=1"), ("window-close", "mvr", "sparse+vlm=null")}
    assert study_runs(tmp_path / "nothing") == []
    table, rows = ladder.curves(str(tmp_path))
    a = [r for r in rows if r["arm"] == "A"]
    assert [r["step"] for r in a] == [10_000, 20_000] and [r["seeds"] for r in a] == [2, 2]
    assert a[0]["success_iqm"] == 0.5 and a[0]["success_low"] <= 0.5 <= a[0]["success_high"]
    assert {r["arm"] for r in rows} == {"A", "B", "C", "E"}
    assert "| window-close | A | task-only/- | 2 |" in table


def test_arm_letters_and_intervals(ladder):
    assert [ladder.arm_name(m, v) for m, v in (("task-only", "-"), ("task-only", "sparse"), ("oracle", "sparse"),
                                               ("mvr", "sparse"), ("mvr", "sparse+w=1"), ("mvr", "sparse+vlm=null"),
                                               ("mvr", "-"))] == ["A", "B", "C", "D", "D", "E", "F"]
    one = ladder.iqm_ci([0.2])
    assert (one.point, one.low, one.high) == (0.2, 0.2, 0.2) and math.isnan(ladder.iqm_ci([]).point)
    i = ladder.iqm_ci([0.0, 0.2, 0.4, 0.2, 1.0])  # IQM: the mean of the middle three
    assert i.point == pytest.approx(0.8 / 3) and i.low <= i.point <= i.high


def test_the_sweep_runs_the_ladder_grid_with_the_reduced_settings_and_the_filters(ladder):
    argv = ladder.sweep_argv("oracle-ladder", 100_000, 2, "/tmp/x", {"env.n_envs": "4"}, ["--tasks", "window-close"])
    assert argv[:9] == ["sweep", "--grid", "oracle-ladder", "--steps", "100000", "--workers", "2", "--out", "/tmp/x"]
    assert argv[9:] == ["--tasks", "window-close", "--set", "env.n_envs=4"]
    assert ladder.PAPER_AGENT["agent.net_arch"] == "256,256,256" and ladder.PAPER_AGENT["env.n_envs"] == "8"
    assert ladder.PAPER_AGENT["agent.gradient_steps"] == "16"
    # the code-calibration ladder lets MVR's 10^4 minimum updates act: no 10-epoch cap (D-paper sets its own)
    assert "mvr.max_epochs" not in ladder.CODE_REDUCED and "mvr.max_epochs" not in ladder.PAPER_AGENT
    assert ladder.REDUCED["mvr.max_epochs"] == "10"


@pytest.fixture(scope="module")
def analysis() -> Any:
    import reports.ladder

    return reports.ladder


def test_the_code_ladders_arms_come_from_method_and_column(analysis):
    cases = {("task-only", "-"): "A", ("task-only", "sparse"): "B", ("oracle", "sparse"): "C w=0.1",
             ("oracle", "sparse+w=1"): "C w=1", ("mvr", "sparse"): "D", ("mvr", "-"): "F",
             ("mvr", "sparse+vlm.synthetic_bias=az000=0.012"): "D-biased",
             ("mvr", "sparse+mvr.score_scale=1"): "D-paper", ("mvr", "sparse+vlm=null"): "E",
             ("mvr", "sparse+reward_from=frozen-rewards-cw10-window-close"): "frozen", ("mvr", "sparse+w=1"): "D w=1"}
    assert {k: analysis.arm(*k) for k in cases} == cases


def test_the_grid_expands_to_the_issues_arms_and_seeds():
    from collections import Counter

    from experiments.grids import GRIDS
    from harness.sweep.expand import expand
    from harness.sweep.spec import SweepSpec
    from reports.ladder import arm
    grid = GRIDS["oracle-ladder-code"]
    sets = tuple(dict(b.sets) for b in grid.blocks)
    runs = expand(SweepSpec(blocks=grid.blocks, names=(grid.name,), block_sets=sets))
    count = Counter((r.cfg.task, arm(r.cfg.method, "+".join(x for x in (r.cfg.variant, r.cfg.label) if x) or "-"))
                    for r in runs)
    wc = {a: count[("window-close", a)] for a in ("A", "B", "C w=0.1", "C w=1", "D", "D-biased", "D-paper", "frozen",
                                                 "E", "F")}
    assert wc == {"A": 5, "B": 10, "C w=0.1": 5, "C w=1": 5, "D": 10, "D-biased": 5, "D-paper": 5, "frozen": 10,
                  "E": 5, "F": 5}
    hps = {a: n for (t, a), n in count.items() if t == "handle-press-side"}
    assert hps == {"A": 3, "B": 3, "C w=1": 3, "D": 3, "frozen": 3, "E": 3}
    d = next(r.cfg for r in runs if r.cfg.method == "mvr" and r.cfg.label is None and r.cfg.variant == "sparse")
    assert (d.vlm.backbone, d.synthetic.bias, d.synthetic.noise) == ("synthetic", "", 0.0)
    assert d.mvr.temperature == 0.1
    paper = next(r.cfg for r in runs if r.cfg.label == "mvr.score_scale=1")
    assert (paper.mvr.temperature, paper.mvr.score_scale, paper.mvr.max_epochs, paper.synthetic.span,
            paper.synthetic.bias) == (1.0, 1.0, 10, 1.0, "az000=0.3")
    frozen = next(r.cfg for r in runs if r.cfg.reward_from)
    assert frozen.reward_from == "frozen-rewards/cw10/window-close" and frozen.synthetic.bias == ""


def test_contrasts_arms_and_refits_from_runs_and_records(analysis, tmp_path):
    def run(rel: str, successes: list[float], updates: str = "", evals_extra: str = "") -> None:
        d = _run(tmp_path, f"window-close/{rel}", successes)
        rows = [f"{10_000 * (i + 1)},{s}{evals_extra}" for i, s in enumerate(successes)]
        head = "step,return_mean,success_rate" + (",progress_mean,f_mean,corr_f_progress" if evals_extra else "")
        (d / "eval.csv").write_text(head + "\n" + "\n".join(f"{r.split(',')[0]},0.0,{r.partition(',')[2]}"
                                                              for r in rows) + "\n")
        if updates:
            (d / "updates.csv").write_text(updates)

    upd = ("step,fit_s,f_rank_corr_prev,r_vlm_rank_corr_prev,recent_w_r_vlm_mean,recent_w_r_vlm_sd\n"
           "10000,1.0,,,-0.2,0.1\n20000,1.0,0.5,0.7,-0.1,0.05\n")
    for seed, s in enumerate([0.2, 0.4]):
        run(f"mvr/sparse/seed{seed}", [0.0, s], upd, ",0.5,0.1,0.8")
    records = tmp_path / "long_table.csv"
    records.write_text("task,method,variant,seed,step,success_rate\n"
                       "window-close,task-only,sparse,0,10000,0.0\nwindow-close,task-only,sparse,0,20000,0.2\n"
                       "window-close,task-only,sparse,1,10000,0.0\nwindow-close,task-only,sparse,1,20000,0.0\n"
                       "window-close,mvr,sparse,0,10000,0.9\n")
    runs = analysis.merge(analysis.runs_from_dirs(tmp_path), analysis.runs_from_records(records))
    assert sorted((r.arm, r.seed, r.source.startswith("record")) for r in runs) == [
        ("B", 0, True), ("B", 1, True), ("D", 0, False), ("D", 1, False), ("D-paper", 0, True)]  # its D: D-paper
    contrasts = analysis.contrast_table(runs)
    # D over all evals: 0.1 and 0.2 (mean 0.15); B: 0.1 and 0.0 (mean 0.05): D - B = 0.10
    assert "| window-close | D - B | does D beat B now? | 2 vs 2 | 0.100 [" in contrasts
    assert "| window-close | D | 2 | 0.150 [" in analysis.arm_table(runs)
    refits = analysis.refit_table(runs)
    assert "| window-close | D | 2 | 4 | 0.500 | 0.700 | -0.150 | 0.075 | 0.800 / 0.800 | 0.500 / 0.500 |" in refits


def test_the_ladders_records_regenerate_every_table_without_the_run_directories(analysis, tmp_path):
    evals = [{"step": 10_000.0, "success_rate": 0.0, "progress_mean": 0.1, "f_mean": -0.2, "corr_f_progress": 0.9},
             {"step": 20_000.0, "success_rate": 0.5, "progress_mean": 0.3, "f_mean": -0.1, "corr_f_progress": 0.7}]
    refits = [{"step": 10_000.0, "f_rank_corr_prev": math.nan, "r_vlm_rank_corr_prev": math.nan,
               "recent_w_r_vlm_mean": -0.2, "recent_w_r_vlm_sd": 0.04},
              {"step": 20_000.0, "f_rank_corr_prev": 0.8, "r_vlm_rank_corr_prev": 0.8,
               "recent_w_r_vlm_mean": -0.1, "recent_w_r_vlm_sd": 0.03}]
    d = analysis.Run("window-close", "D", 3, {10_000: 0.0, 20_000: 0.5}, "/runs/cw10/window-close/mvr/sparse/seed3",
                     refits, evals)
    b = analysis.Run("handle-press-side", "B", 0, {10_000: 0.1}, "record /old/seed0")
    analysis.write_ladder_records([d, b], tmp_path)
    back = {(r.task, r.arm, r.seed): r for r in analysis.runs_from_ladder_records(tmp_path)}
    assert set(back) == {("window-close", "D", 3), ("handle-press-side", "B", 0)}
    rd = back[("window-close", "D", 3)]
    assert rd.success == d.success and rd.source == "record /runs/cw10/window-close/mvr/sparse/seed3"
    assert rd.evals == evals  # f and progress on the evaluations come back
    assert [u["step"] for u in rd.refits] == [10_000.0, 20_000.0] and "f_rank_corr_prev" not in rd.refits[0]
    assert rd.refits[1]["f_rank_corr_prev"] == 0.8  # a missing cell stays missing, a number comes back exactly
    assert back[("handle-press-side", "B", 0)].source == "record /old/seed0"  # not "record record ..."
    assert analysis.refit_table([d]) == analysis.refit_table([rd])
    bare = analysis.Run("window-close", "frozen", 0, {10_000: 0.0}, "record x", [], [{"step": 1e4, "success_rate": 0}])
    assert "| frozen |" not in analysis.refit_table([bare])  # a record of success alone measures nothing
    assert analysis.runs_from_ladder_records(tmp_path / "none") == []


def test_fresh_runs_win_over_the_ladders_records_which_win_over_the_first_ladders(analysis):
    def run(seed: int, success: float, source: str) -> Any:
        return analysis.Run("window-close", "B", seed, {10_000: success}, source)

    merged = analysis.merge([run(0, 1.0, "/fresh")], [run(0, 0.5, "record a"), run(1, 0.5, "record a")],
                            [run(1, 0.0, "record b"), run(2, 0.0, "record b")])
    assert sorted((r.seed, r.source) for r in merged) == [(0, "/fresh"), (1, "record a"), (2, "record b")]


def test_curves_from_runs_take_the_seeds_evaluated_at_each_step(analysis):
    runs = [analysis.Run("window-close", "D", s, {10_000: v, 20_000: v}, "x") for s, v in enumerate((0.0, 0.2, 0.4))]
    runs.append(analysis.Run("window-close", "D", 9, {10_000: 1.0}, "x"))  # a run with one evaluation
    rows = analysis.curve_rows(runs)
    assert [(r["step"], r["seeds"]) for r in rows] == [(10_000, 4), (20_000, 3)]
    assert rows[0]["success_iqm"] == pytest.approx(0.3)  # IQM of 0, .2, .4, 1: the middle two
    assert rows[1]["success_iqm"] == pytest.approx(0.2)
    assert "| window-close | D | 4 | 0.30 0.20 |" in analysis.curve_table(rows)


def test_arms_narrow_the_code_grid_to_their_own_blocks_and_seeds(ladder, monkeypatch):
    from experiments import GRIDS
    from harness.sweep.expand import count_grid

    monkeypatch.setitem(GRIDS, "oracle-ladder-code", GRIDS["oracle-ladder-code"])  # restored after the test
    arms = [ladder.block_arm(b) for b in GRIDS["oracle-ladder-code"].blocks]
    assert arms == ["A", "B", "C", "D", "frozen", "E", "D-biased", "D-paper", "F", "A", "B", "C", "D", "frozen", "E"]
    ladder.only_arms("oracle-ladder-code", ["E", "F"])
    assert count_grid("oracle-ladder-code") == 5 + 5 + 3  # E (5 + 3 on handle-press-side), F (5)
    with pytest.raises(SystemExit, match="unknown arm.*G.*valid: A, B, C"):
        ladder.only_arms("oracle-ladder-code", ["G"])


def test_records_of_runs_stopped_before_their_budget_are_left_out(analysis, tmp_path):
    table = tmp_path / "long_table.csv"
    table.write_text("task,method,variant,seed,step,success_rate,complete\n"
                     "window-close,mvr,sparse+vlm=null,5,10000,0.0,True\nwindow-close,mvr,sparse+vlm=null,5,20000,0.1,True\n"
                     "window-close,mvr,sparse+vlm=null,6,10000,0.3,False\n")
    runs = analysis.runs_from_records(table, None)
    assert [(r.arm, r.seed, r.success) for r in runs] == [("E", 5, {10_000: 0.0, 20_000: 0.1})]


def test_the_first_ladders_d_stands_for_d_paper_and_nothing_else_of_its_mvr_runs(analysis, tmp_path):
    table = tmp_path / "long_table.csv"
    rows = ["window-close,task-only,sparse,0", "window-close,mvr,sparse,0", "window-close,mvr,sparse+w=1,0",
            "window-close,mvr,sparse+vlm=null,0", "window-close,mvr,,0"]
    table.write_text("task,method,variant,seed,step,success_rate\n" + "".join(f"{r},10000,0.5\n" for r in rows))
    assert sorted(r.arm for r in analysis.runs_from_records(table)) == ["B", "D-paper"]  # E and F: other settings
