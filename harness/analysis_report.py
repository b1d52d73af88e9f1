"""The files ``harness analyze`` writes: the paper's three reward-quality tables (``tab:reward_correlation_app``,
``tab:vlm_reward_quality_app``, ``tab:vlm_corr_appendix``) in Markdown and LaTeX, the Markdown report around them,
the per-trajectory CSV, the JSON summary and the |r_VLM| decay curve (CSV and figure).

Tables are written with `reports.tabular`'s writers, as the report's tables are.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

from harness.analysis_results import MIN_SEGMENTS, RunAnalysis
from reports.tabular import latex_float, latex_tabular, markdown_table, tex_escape
from runtime.evaluation import LAST_STEPS
from runtime.runs import atomic_write_json, atomic_write_text


def _num(v: float, pct: bool = False) -> str:
    if not math.isfinite(v):
        return "n/a"
    return f"{100 * v:.0f}%" if pct else f"{v:.2f}"


def _sym(symbol: str, sup: str, latex: bool) -> str:
    return f"${symbol}^{{\\text{{{tex_escape(sup)}}}}}$" if latex else f"{symbol}^{sup}"


def _tabular(header: list[str], rows: list[list[str]], caption: str, label: str) -> str:
    """The paper's appendix layout: a small ``[h]`` float, header words bold (math headers as they are)."""
    bold = [h if h.startswith("$") else f"\\textbf{{{h}}}" for h in header]
    return latex_float(latex_tabular(bold, rows), caption, label, placement="h", size=r"\scriptsize") + "\n"


def _row_labels(runs: Sequence[RunAnalysis]) -> list[str]:
    """The backbone names, with the run added where two runs share a backbone."""
    names = [r.backbone for r in runs]
    return [n if names.count(n) == 1 else f"{n} ({r.label})" for n, r in zip(names, runs, strict=True)]


def correlation_table(run: RunAnalysis, latex: bool) -> tuple[list[str], list[list[str]]]:
    """tab:reward_correlation_app: signal | Pearson vs success | Pearson vs r_task."""
    c = run.correlations()
    rows = [[f"Raw VLM similarity {_sym('f', 'VLM', latex)}", *(_num(c["f_vlm"][k]) for k in ("success", "return"))]]
    for sym, title in run.signal_titles.items():
        rows.append([f"{title} {_sym(sym, run.method_title, latex)}",
                     *(_num(c[f"signal:{sym}"][k]) for k in ("success", "return"))])
    rows.append([f"Shaped reward {_sym('r', run.method_title, latex)}",
                 *(_num(c["shaped_mean"][k]) for k in ("success", "return"))])
    task = "$r^{task}$" if latex else "r_task"
    return ["Signal", "Pearson vs success", f"Pearson vs {task}"], rows


def _signal_columns(runs: Sequence[RunAnalysis]) -> list[tuple[str, str]]:
    """(symbol, method title) of every learned signal in any run, first seen first."""
    out: list[tuple[str, str]] = []
    for r in runs:
        out += [(s, r.method_title) for s in r.signal_titles if (s, r.method_title) not in out]
    return out


def quality_table(runs: Sequence[RunAnalysis], latex: bool) -> tuple[list[str], list[list[str]]]:
    """tab:vlm_reward_quality_app: backbone | corr(f^VLM, r_task) | negative trajectories | corr(f^M, r_task)."""
    task = "r^{task}" if latex else "r_task"
    cols = _signal_columns(runs)
    header = ["Backbone", _corr_head(_sym("f", "VLM", latex), task, latex), "Negative traj.",
              *(_corr_head(_sym(s, t, latex), task, latex) for s, t in cols)]
    rows = []
    for label, r in zip(_row_labels(runs), runs, strict=True):
        c, (frac, _) = r.correlations(), r.negative_fraction()
        rows.append([tex_escape(label) if latex else label, _num(c["f_vlm"]["return"]), _num(frac, pct=True).replace(
            "%", r"\%" if latex else "%"),
            *(_num(c[f"signal:{s}"]["return"]) if t == r.method_title and s in r.signal_titles else "n/a"
              for s, t in cols)])
    return header, rows


def success_table(runs: Sequence[RunAnalysis], latex: bool) -> tuple[list[str], list[list[str]]]:
    """tab:vlm_corr_appendix: backbone | corr(f^VLM, success) | corr(f^M, success) | corr(r^M, success)."""
    cols = _signal_columns(runs)
    titles = list(dict.fromkeys(r.method_title for r in runs))
    header = ["Backbone", _corr_head(_sym("f", "VLM", latex), "success", latex, text=True),
              *(_corr_head(_sym(s, t, latex), "success", latex, text=True) for s, t in cols),
              *(_corr_head(_sym("r", t, latex), "success", latex, text=True) for t in titles)]
    rows = []
    for label, r in zip(_row_labels(runs), runs, strict=True):
        c = r.correlations()
        rows.append([tex_escape(label) if latex else label, _num(c["f_vlm"]["success"]),
                     *(_num(c[f"signal:{s}"]["success"]) if t == r.method_title and s in r.signal_titles else "n/a"
                       for s, t in cols),
                     *(_num(c["shaped_mean"]["success"]) if t == r.method_title else "n/a" for t in titles)])
    return header, rows


def _corr_head(x: str, y: str, latex: bool, text: bool = False) -> str:
    if not latex:
        return f"corr({x}, {y})"
    inner = x.strip("$")
    other = f"\\,\\text{{{y}}}" if text else f" {y}"
    return f"$\\text{{corr}}({inner},{other})$"


def markdown_report(runs: Sequence[RunAnalysis]) -> str:
    """The three tables, the decay statistic and what was measured, as one Markdown document."""
    out = ["# Reward-signal quality (harness analyze)", ""]
    for r in runs:
        s = r.summary()
        out += [f"## {r.label}", "",
                f"Checkpoint `{r.checkpoint}/` (step {r.step:,}); {s['episodes']} episodes of the run's evaluation "
                f"protocol ({s['filmed']} long enough for a segment), filmed with {r.backbone}; success: "
                f"{r.success_rule}; success rate {s['success_rate']:.2f}, mean return {s['return_mean']:.2f}.", "",
                "Reward-signal correlations (tab:reward_correlation_app):", "",
                markdown_table(*correlation_table(r, latex=False)),
                f"Mean |r_VLM| over the last {LAST_STEPS} steps of successful episodes now: "
                f"{_num(s['abs_r_vlm_last100_success'])}. Over training ({r.history_source}): "
                + (", ".join(f"{v:.4g} @ {st:,}" for st, v in r.history) or "no points")
                + (f"; the last is {100 * s['decay_ratio']:.0f}% of the first positive one (paper: about 23%)."
                   if math.isfinite(s["decay_ratio"]) else "."), ""]
        frac, n = r.negative_fraction()
        c = s["correlations"]
        per_step = ", ".join(f"{name} {_num(c[key]['task_mean'])}" for key, name in (
            ("f_vlm", "f^VLM"), *((f"signal:{k}", f"{k}^{r.method_title}") for k in r.signal_titles),
            ("shaped_mean", f"r^{r.method_title}")))
        out += [f"Against the mean task reward per step instead of the return (they differ where episodes end "
                f"early): {per_step}.", "",
                f"Per-trajectory corr(f^VLM, r_task) over segments is defined for {n} of {s['episodes']} "
                f"trajectories (at least {MIN_SEGMENTS} segments, not constant).", ""]
    out += ["## Across runs", "", "Correlation with r_task and negatively correlated trajectories "
            "(tab:vlm_reward_quality_app):", "", markdown_table(*quality_table(runs, latex=False)),
            "Correlation with success (tab:vlm_corr_appendix):", "", markdown_table(*success_table(runs, latex=False))]
    return "\n".join(out)


def latex_tables(runs: Sequence[RunAnalysis]) -> dict[str, str]:
    """File name -> LaTeX of the three tables (booktabs, the paper's layout)."""
    parts: list[str] = []
    for r in runs:
        header, rows = correlation_table(r, latex=True)
        parts.append(_tabular(header, rows, f"\\textbf{{Reward-signal correlations ({tex_escape(r.label)}).}}",
                              "tab:reward_correlation_app" if len(runs) == 1 else
                              f"tab:reward_correlation_app:{len(parts)}"))
    return {
        "reward_correlation.tex": "\n".join(parts),
        "vlm_reward_quality.tex": _tabular(*quality_table(runs, latex=True),
                                           r"\textbf{Correlation with $r^{task}$ and fraction of negatively "
                                           r"correlated trajectories.}", "tab:vlm_reward_quality_app"),
        "vlm_corr.tex": _tabular(*success_table(runs, latex=True),
                                 r"\textbf{Correlation with success across VLM backbones.}", "tab:vlm_corr_appendix"),
    }


def trajectories_csv(runs: Sequence[RunAnalysis]) -> str:
    """One row per analysed trajectory of every run: the run, `Trajectory`'s numbers, one column per learned signal."""
    symbols = list(dict.fromkeys(s for r in runs for s in r.signal_titles))
    fields = ["run", "episode", "length", "task_return", "task_mean", "success", "f_vlm", *symbols, "r_vlm_mean",
              "shaped_mean", "abs_r_vlm_last", "segment_corr", "n_segments"]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=fields)
    w.writeheader()
    for r in runs:
        for t in r.trajectories:
            row = {k: v for k, v in asdict(t).items() if k != "signals"}
            w.writerow({"run": r.label, **row, **{s: t.signals.get(s, "") for s in symbols}})
    return buf.getvalue()


def decay_plot(runs: Sequence[RunAnalysis], path: Path) -> Path | None:
    """|r_VLM| of successful episodes' last 100 steps over training, one line per run (None: nothing to plot)."""
    if not any(r.history for r in runs):
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.2))
    for r in runs:
        if r.history:
            ax.plot([s for s, _ in r.history], [v for _, v in r.history], marker="o", ms=3, label=r.label)
    ax.set_xlabel("environment steps")
    ax.set_ylabel(f"mean |r_VLM|, last {LAST_STEPS} steps\nof successful episodes")
    ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def write_outputs(runs: Sequence[RunAnalysis], out: Path) -> list[Path]:
    """Write the Markdown report, LaTeX tables, per-trajectory CSV, JSON summary and decay curve into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    written = [out / "reward_quality.md"]
    atomic_write_text(written[0], markdown_report(runs))
    for name, text in latex_tables(runs).items():
        atomic_write_text(out / name, text)
        written.append(out / name)
    atomic_write_text(out / "trajectories.csv", trajectories_csv(runs))
    atomic_write_json(out / "analysis.json", _finite([r.summary() for r in runs]))
    written += [out / "trajectories.csv", out / "analysis.json"]
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["run", "step", "abs_r_vlm_last100_success", "source"])
    for r in runs:
        w.writerows([r.label, s, v, "history"] for s, v in r.history)
        now = r.abs_r_vlm_success()
        w.writerow([r.label, r.step, now if math.isfinite(now) else "", "analysis"])
    atomic_write_text(out / "decay.csv", buf.getvalue())
    written.append(out / "decay.csv")
    if (png := decay_plot(runs, out / "decay.png")) is not None:
        written.append(png)
    return written


def _finite(obj: Any) -> Any:
    """nan/inf -> None, so the JSON is standard."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite(v) for v in obj]
    return obj
