"""The oracle ladder's analysis at MVR's code calibration (grid ``oracle-ladder-code``): arms, seeds, contrasts.

Per run, the success rate over all its evaluations (and at the last); per arm, the IQM over seeds with a 95 %
stratified-bootstrap interval; the contrasts the issue asks for as mean differences with bootstrap intervals
(`core.stats.difference_interval`): D - B, frozen - D, frozen - C, D-biased - D. Runs whose settings did not change
since the first ladder (A, B, C: no VLM in their path) may come from its recorded ``long_table.csv`` instead of a
run directory (``--records``); B seed 0 rerun on 2026-12-22 reproduced its recorded evaluations exactly.

Per MVR run, from its own tables: how far each refit moved the reward on the agent's recent states
(updates.csv ``f_rank_corr_prev``, ``r_vlm_rank_corr_prev``), what it handed the agent there
(``recent_w_r_vlm_mean``/``_sd``), and f against the oracle's progress on its evaluation rollouts (eval.csv
``f_mean``, ``progress_mean``, ``corr_f_progress``).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from core.run_format import read_table
from core.stats import Interval, difference_interval, stratified_bootstrap_ci

ARMS = ("A", "B", "C w=0.1", "C w=1", "D", "D-biased", "D-paper", "frozen", "E", "F")
"""The arms in table order."""
CONTRASTS = (("D", "B", "does D beat B now?"), ("frozen", "D", "does online re-fitting hurt? (frozen > D)"),
             ("frozen", "C w=0.1", "is f itself misaligned? (frozen < C at the same w)"),
             ("D-biased", "D", "does the scorer's bias hurt? (D-biased < D)"), ("D", "D-paper", "the calibration: "
             "code (D) against paper-literal (D-paper)"), ("E", "B", "the null scorer does nothing (E = B)"))


def arm(method: str, column: str) -> str:
    """The arm of a run from its method and run-directory column (``sparse+reward_from=...``, ``-``)."""
    if method == "task-only":
        return "B" if column.startswith("sparse") else "A"
    if method == "oracle":
        return "C w=1" if "w=1" in column else "C w=0.1"
    if method == "mvr":
        if not column.startswith("sparse"):
            return "F"
        for key, name in (("reward_from", "frozen"), ("null", "E"), ("synthetic_bias", "D-biased"),
                          ("score_scale", "D-paper")):
            if key in column:
                return name
        return "D"
    return "?"


@dataclass
class Run:
    """One run's evaluations (step -> success rate) and, for MVR, its refit and evaluation measurements."""

    task: str
    arm: str
    seed: int
    success: dict[int, float]
    source: str
    refits: list[dict[str, float]] = field(default_factory=list)
    evals: list[dict[str, float]] = field(default_factory=list)

    @property
    def overall(self) -> float:
        return float(np.mean(list(self.success.values()))) if self.success else math.nan

    @property
    def final(self) -> float:
        return self.success[max(self.success)] if self.success else math.nan


def runs_from_dirs(out: Path) -> list[Run]:
    """Every finished run under ``out`` (``cw10/<task>/<method>/[<column>/]seed<k>/summary.json``)."""
    found = []
    for summary in sorted(Path(out).glob("cw10/**/seed*/summary.json")):
        run = summary.parent
        parts = run.relative_to(Path(out) / "cw10").parts
        task, method, column = parts[0], parts[1], "/".join(parts[2:-1]) or "-"
        evals = read_table(run / "eval.csv")  # (empty cells are absent: read with .get)
        found.append(Run(task, arm(method, column), int(parts[-1].removeprefix("seed")),
                         {int(e["step"]): e["success_rate"] for e in evals}, str(run),
                         [u for u in read_table(run / "updates.csv") if "fit_s" in u], evals))
    return found


def runs_from_records(path: Path, arms: Iterable[str] = ("A", "B", "C w=0.1", "C w=1")) -> list[Run]:
    """The first ladder's recorded runs of ``arms`` (its ``long_table.csv``: one row per run and evaluation)."""
    keep, by_run = set(arms), {}
    with path.open() as fh:
        for r in csv.DictReader(fh):
            column = r["variant"] or "-"  # (the table's variant column holds the run's column: variant+label)
            name = arm(r["method"], column)
            if name in keep:
                run = by_run.setdefault((r["task"], name, int(r["seed"])),
                                        Run(r["task"], name, int(r["seed"]), {}, f"record {path.name}"))
                run.success[int(float(r["step"]))] = float(r["success_rate"])
    return list(by_run.values())


def merge(fresh: list[Run], records: list[Run]) -> list[Run]:
    """Fresh runs, plus the recorded ones of (task, arm, seed) not run afresh."""
    have = {(r.task, r.arm, r.seed) for r in fresh}
    return fresh + [r for r in records if (r.task, r.arm, r.seed) not in have]


def iqm_ci(values: list[float]) -> Interval:
    """IQM over seeds with its 95 % stratified-bootstrap interval (the reports' estimator, `core.stats`)."""
    v = np.asarray([x for x in values if math.isfinite(x)], np.float64)
    return stratified_bootstrap_ci([v], "iqm") if len(v) else Interval(math.nan, math.nan, math.nan)


def _cell(i: Interval, digits: int = 3) -> str:
    return "–" if not math.isfinite(i.point) else f"{i.point:.{digits}f} [{i.low:.{digits}f}, {i.high:.{digits}f}]"


def arm_table(runs: list[Run]) -> str:
    """Per task and arm: seeds, success over all evaluations and at the last (IQM [95 % CI]), and where from."""
    lines = ["| task | arm | seeds | success over all evals (IQM [95 % CI]) | final success (IQM [95 % CI]) | runs |",
             "|---|---|---|---|---|---|"]
    for task in sorted({r.task for r in runs}, reverse=True):
        for name in ARMS:
            rs = sorted((r for r in runs if r.task == task and r.arm == name), key=lambda r: r.seed)
            if not rs:
                continue
            src = "recorded" if all(r.source.startswith("record") for r in rs) else \
                "mixed" if any(r.source.startswith("record") for r in rs) else "new"
            lines.append(f"| {task} | {name} | {len(rs)} | {_cell(iqm_ci([r.overall for r in rs]))} | "
                         f"{_cell(iqm_ci([r.final for r in rs]))} | {src} |")
    return "\n".join(lines) + "\n"


def contrast_table(runs: list[Run]) -> str:
    """The issue's questions as mean differences of success over all evaluations, with bootstrap intervals."""
    lines = ["| task | contrast | question | seeds | difference of means [95 % CI] |", "|---|---|---|---|---|"]
    for task in sorted({r.task for r in runs}, reverse=True):
        for a, b, question in CONTRASTS:
            xa = [r.overall for r in runs if r.task == task and r.arm == a]
            xb = [r.overall for r in runs if r.task == task and r.arm == b]
            if xa and xb:
                lines.append(f"| {task} | {a} - {b} | {question} | {len(xa)} vs {len(xb)} | "
                             f"{_cell(difference_interval(xa, xb))} |")
    return "\n".join(lines) + "\n"


def first_step_above(runs: list[Run], level: float = 0.0) -> dict[tuple[str, str], float]:
    """Per (task, arm): the first evaluation step at which the arm's mean success exceeds ``level``."""
    out: dict[tuple[str, str], float] = {}
    for key in {(r.task, r.arm) for r in runs}:
        rs = [r for r in runs if (r.task, r.arm) == key]
        steps = sorted({s for r in rs for s in r.success})
        hit = [s for s in steps if np.mean([r.success.get(s, math.nan) for r in rs]) > level]
        out[key] = float(hit[0]) if hit else math.nan
    return out


def refit_table(runs: list[Run]) -> str:
    """Per MVR arm and task, over its runs' refits and evaluations: how far each refit moves the reward, what it
    hands the agent, and whether f climbs with the oracle's progress on the agent's own evaluation rollouts."""
    lines = ["| task | arm | runs | refits | Spearman(f_new, f_prev) | Spearman(r_new, r_prev) | "
             "w r_VLM mean (recent) | w r_VLM sd (recent) | corr(f, progress) on eval: first / last | "
             "progress on eval: first / last | f on eval: first / last |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]

    def m(values: list[float]) -> str:
        v = [x for x in values if math.isfinite(x)]
        return f"{np.mean(v):.3f}" if v else "–"

    for task in sorted({r.task for r in runs}, reverse=True):
        for name in ("D", "D-biased", "D-paper", "frozen", "E", "F"):
            rs = [r for r in runs if r.task == task and r.arm == name and r.evals]
            if not rs:
                continue
            fits = [u for r in rs for u in r.refits]
            first = [r.evals[0] for r in rs]
            last = [r.evals[-1] for r in rs]

            def col(rows: list[dict[str, float]], key: str) -> list[float]:
                return [x.get(key, math.nan) for x in rows]

            lines.append(
                f"| {task} | {name} | {len(rs)} | {len(fits)} | {m(col(fits, 'f_rank_corr_prev'))} | "
                f"{m(col(fits, 'r_vlm_rank_corr_prev'))} | {m(col(fits, 'recent_w_r_vlm_mean'))} | "
                f"{m(col(fits, 'recent_w_r_vlm_sd'))} | {m(col(first, 'corr_f_progress'))} / "
                f"{m(col(last, 'corr_f_progress'))} | {m(col(first, 'progress_mean'))} / "
                f"{m(col(last, 'progress_mean'))} | {m(col(first, 'f_mean'))} / {m(col(last, 'f_mean'))} |")
    return "\n".join(lines) + "\n"
