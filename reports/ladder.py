"""The oracle ladder's analysis at MVR's code calibration (grid ``oracle-ladder-code``, run by
``benchmarks/oracle_ladder.py``): arms, seeds, contrasts, curves and the ladder's own records.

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
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from core.run_format import CONFIG_FILE, EVAL_FILE, UPDATES_FILE, read_table
from core.stats import Interval, difference_interval, stratified_bootstrap_ci
from reports.load import load_runs

ARMS = ("A", "B", "C w=0.1", "C w=1", "D", "D-biased", "D-paper", "frozen", "E", "F")
"""The arms in table order."""
MVR_ARMS = ("D", "D-biased", "D-paper", "frozen", "E", "F")
"""The arms that run MVR: their evaluations carry f and progress, their updates the refits."""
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
        weight = [part for part in column.split("+") if part.startswith(("w=", "mvr.weight="))]
        if weight:  # (the first ladder's MVR at another w: no arm of this ladder)
            return f"D {weight[0].rpartition('.')[2]}"
        for keys, name in ((("reward_from",), "frozen"), (("null",), "E"),
                           (("synthetic_bias", "synthetic.bias"), "D-biased"), (("score_scale",), "D-paper")):
            if any(key in column for key in keys):  # the bias under its old key (run labels) or today's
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
    """Every finished CW10 run under ``out`` (`reports.load.load_runs`), with its evaluation and refit tables."""
    if not Path(out).is_dir() or not any(Path(out).rglob(CONFIG_FILE)):
        return []
    found = []
    for rec in load_runs(out):
        if rec.suite != "cw10" or not rec.complete:
            continue
        found.append(Run(rec.task, arm(rec.method, rec.variant or "-"), rec.seed,
                         {e.step: e.success_rate for e in rec.evals}, str(rec.path),
                         [u for u in read_table(rec.path / UPDATES_FILE) if "fit_s" in u],
                         read_table(rec.path / EVAL_FILE)))  # (empty cells are absent: read with .get)
    return found


FIRST_LADDER_ARMS = {"A": "A", "B": "B", "C w=0.1": "C w=0.1", "C w=1": "C w=1", "D": "D-paper"}
"""The first ladder's arms whose runs the code ladder shares, and the arm each is here: A, B and C have no VLM in
their path; the first ladder's D is D-paper (the same config, run ids differing only by D-paper's directory
label ``mvr.score_scale=1``, which names the run and enters neither its training nor its identity otherwise)."""


def runs_from_records(path: Path, arms: Mapping[str, str] | None = FIRST_LADDER_ARMS) -> list[Run]:
    """Recorded runs from a report's ``long_table.csv`` (one row per run and evaluation): the first ladder's
    (``arms`` maps the arm a row reads as to the arm it stands for; others are left out), or with ``arms`` None
    every arm of an earlier code ladder whose run directories are gone. A run the table marks incomplete (stopped
    before its budget) is left out: its success over all evaluations is not comparable."""
    by_run: dict[tuple[str, str, int], Run] = {}
    with path.open() as fh:
        for r in csv.DictReader(fh):
            if r.get("complete", "True") == "False":
                continue
            read_as = arm(r["method"], r["variant"] or "-")  # (the table's variant column: the run's column)
            name = read_as if arms is None else arms.get(read_as)
            if name is not None:
                run = by_run.setdefault((r["task"], name, int(r["seed"])),
                                        Run(r["task"], name, int(r["seed"]), {},
                                            f"record {r.get('path') or path.name}"))
                run.success[int(float(r["step"]))] = float(r["success_rate"])
    return list(by_run.values())


RECORD_RUNS, RECORD_REFITS = "ladder_runs.csv", "ladder_refits.csv"
"""The ladder's own records, written beside its tables: every run's evaluations (with f and progress on them) and
refits, so a later report regenerates from them when the run directories are gone (`runs_from_ladder_records`)."""
EVAL_KEYS = ("success_rate", "progress_mean", "f_mean", "corr_f_progress")
REFIT_KEYS = ("f_rank_corr_prev", "r_vlm_rank_corr_prev", "recent_w_r_vlm_mean", "recent_w_r_vlm_sd")


def _origin(source: str) -> str:
    """Where a run's numbers first came from (its run directory, or the record it was read from)."""
    return source.removeprefix("record ")


def write_ladder_records(runs: list[Run], folder: Path) -> None:
    """``ladder_runs.csv`` and ``ladder_refits.csv`` in ``folder``: every run's evaluations and refits."""
    head = ("task", "arm", "seed", "source", "step")
    with (folder / RECORD_RUNS).open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow((*head, *EVAL_KEYS))
        for r in sorted(runs, key=lambda r: (r.task, r.arm, r.seed)):
            extra = {int(e["step"]): e for e in r.evals if "step" in e}
            for step in sorted(r.success):
                e = {**extra.get(step, {}), "success_rate": r.success[step]}
                w.writerow((r.task, r.arm, r.seed, _origin(r.source), step, *(_num(e.get(k)) for k in EVAL_KEYS)))
    with (folder / RECORD_REFITS).open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow((*head, *REFIT_KEYS))
        for r in sorted(runs, key=lambda r: (r.task, r.arm, r.seed)):
            for u in r.refits:
                w.writerow((r.task, r.arm, r.seed, _origin(r.source), int(u.get("step", -1)),
                            *(_num(u.get(k)) for k in REFIT_KEYS)))


def _num(x: float | None) -> str:
    """A table cell: empty for a missing or non-finite value."""
    return "" if x is None or not math.isfinite(x) else repr(float(x))


def _record_rows(path: Path, keys: tuple[str, ...]) -> list[tuple[tuple[str, str, int], str, dict[str, float]]]:
    """The rows of one of the ladder's record files: (task, arm, seed), source, and the numeric cells present."""
    if not path.is_file():
        return []
    with path.open() as fh:
        return [((r["task"], r["arm"], int(r["seed"])), r["source"],
                 {k: float(r[k]) for k in ("step", *keys) if r.get(k, "") != ""}) for r in csv.DictReader(fh)]


def runs_from_ladder_records(folder: Path) -> list[Run]:
    """The runs `write_ladder_records` kept in ``folder`` (none if it holds no records)."""
    by_run: dict[tuple[str, str, int], Run] = {}
    for key, source, cells in _record_rows(folder / RECORD_RUNS, EVAL_KEYS):
        run = by_run.setdefault(key, Run(*key, {}, f"record {source}"))
        run.success[int(cells["step"])] = cells["success_rate"]
        if run.arm in MVR_ARMS:
            run.evals.append(cells)
    for key, _, cells in _record_rows(folder / RECORD_REFITS, REFIT_KEYS):
        if key in by_run:
            by_run[key].refits.append(cells)
    return list(by_run.values())


def merge(fresh: list[Run], *records: list[Run]) -> list[Run]:
    """Fresh runs, plus the recorded ones of (task, arm, seed) not run afresh; earlier record lists win over
    later ones."""
    out = list(fresh)
    for rs in records:
        have = {(r.task, r.arm, r.seed) for r in out}
        out += [r for r in rs if (r.task, r.arm, r.seed) not in have]
    return out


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


def _measured(run: Run) -> bool:
    """Whether a run carries the refit or evaluation measurements (a record of success alone does not)."""
    return bool(run.refits) or any(k in e for e in run.evals for k in EVAL_KEYS[1:])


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
        for name in MVR_ARMS:
            rs = [r for r in runs if r.task == task and r.arm == name and _measured(r)]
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


def curve_rows(runs: list[Run]) -> list[dict[str, Any]]:
    """Success against steps per task and arm: the IQM over the seeds evaluated at that step, with its 95 %
    stratified-bootstrap interval (one row per task, arm and step)."""
    rows: list[dict[str, Any]] = []
    for task in sorted({r.task for r in runs}, reverse=True):
        for name in ARMS:
            rs = [r for r in runs if r.task == task and r.arm == name]
            for step in sorted({s for r in rs for s in r.success}):
                vals = [r.success[step] for r in rs if step in r.success]
                i = iqm_ci(vals)
                rows.append({"task": task, "arm": name, "step": step, "seeds": len(vals), "success_iqm": i.point,
                             "success_low": i.low, "success_high": i.high})
    return rows


def curve_table(rows: list[dict[str, Any]]) -> str:
    """The curves as Markdown: per task and arm, IQM success at each evaluation."""
    lines = ["| task | arm | seeds | success at each evaluation (IQM; steps 10^4, 2*10^4, ...) |", "|---|---|---|---|"]
    keys = list(dict.fromkeys((str(r["task"]), str(r["arm"])) for r in rows))
    for task, name in keys:
        rs = [r for r in rows if (r["task"], r["arm"]) == (task, name)]
        cells = " ".join(f"{r['success_iqm']:.2f}" for r in rs)
        lines.append(f"| {task} | {name} | {max(r['seeds'] for r in rs)} | {cells} |")
    return "\n".join(lines) + "\n"
