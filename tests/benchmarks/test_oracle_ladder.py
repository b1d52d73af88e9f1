"""benchmarks/oracle_ladder.py: finding every arm's runs (the method's own runs too), success curves with 95 %
intervals, the arm letters, and the sweep command it runs."""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def ladder() -> Any:
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        import oracle_ladder

        yield oracle_ladder
    finally:
        sys.path.remove(str(ROOT / "benchmarks"))


def _run(root: Path, rel: str, successes: list[float]) -> None:
    run = root / "cw10" / rel
    run.mkdir(parents=True)
    rows = [f"{10_000 * (i + 1)},{s}" for i, s in enumerate(successes)]
    (run / "eval.csv").write_text("step,success_rate\n" + "\n".join(rows) + "\n")


def test_runs_of_a_method_itself_and_of_its_variants_are_both_found(ladder, tmp_path):
    _run(tmp_path, "window-close/task-only/seed0", [0.0, 0.5])        # A: the method itself has no variant folder
    _run(tmp_path, "window-close/task-only/seed1", [1.0, 1.0])
    _run(tmp_path, "window-close/task-only/sparse/seed0", [0.0, 0.0])  # B
    _run(tmp_path, "window-close/oracle/sparse+oracle.weight=1/seed0", [0.2, 0.4])  # C
    _run(tmp_path, "window-close/mvr/sparse+vlm=null/seed0", [0.0, 0.1])  # E
    found = {(t, m, v) for t, m, v, _ in ladder.run_dirs(str(tmp_path), "eval.csv")}
    assert found == {("window-close", "task-only", "-"), ("window-close", "task-only", "sparse"),
                     ("window-close", "oracle", "sparse+oracle.weight=1"), ("window-close", "mvr", "sparse+vlm=null")}
    table, rows = ladder.curves(str(tmp_path))
    a = [r for r in rows if r["arm"] == "A"]
    assert [r["step"] for r in a] == [10_000, 20_000] and [r["seeds"] for r in a] == [2, 2]
    assert a[0]["success_mean"] == 0.5 and a[0]["success_ci95"] == pytest.approx(12.706 * math.sqrt(0.5) / math.sqrt(2))
    assert {r["arm"] for r in rows} == {"A", "B", "C", "E"}
    assert "| window-close | A | task-only/- | 2 |" in table


def test_arm_letters_and_intervals(ladder):
    assert [ladder.arm_name(m, v) for m, v in (("task-only", "-"), ("task-only", "sparse"), ("oracle", "sparse"),
                                               ("mvr", "sparse"), ("mvr", "sparse+w=1"), ("mvr", "sparse+vlm=null"),
                                               ("mvr", "-"))] == ["A", "B", "C", "D", "D", "E", "F"]
    assert ladder.mean_ci([0.2]) == (0.2, 0.0)
    m, h = ladder.mean_ci([0.0, 0.2, 0.4])
    assert m == pytest.approx(0.2) and h == pytest.approx(4.303 * 0.2 / math.sqrt(3))


def test_the_sweep_runs_the_ladder_grid_with_the_reduced_settings_and_the_filters(ladder):
    argv = ladder.sweep_argv(100_000, 2, "/tmp/x", {"env.n_envs": "4"}, ["--tasks", "window-close"])
    assert argv[:9] == ["sweep", "--grid", "oracle-ladder", "--steps", "100000", "--workers", "2", "--out", "/tmp/x"]
    assert argv[9:] == ["--tasks", "window-close", "--set", "env.n_envs=4"]
    assert ladder.PAPER_AGENT["agent.net_arch"] == "256,256,256" and ladder.PAPER_AGENT["env.n_envs"] == "8"
    assert ladder.PAPER_AGENT["agent.gradient_steps"] == "16"
