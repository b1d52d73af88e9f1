"""``harness analyze``: the paper's reward-quality study of a trained run (appendix "Reward Correlation Analysis").

The run's policy plays N episodes of its evaluation protocol (`harness.trained`); every episode is filmed from
every view the method films from and scored by the run's backbone (the synthetic instrument scores states,
real backbones see rendered frames), cut into the method's segments. Per trajectory:

- f^VLM: the mean over its segments (and views) of the backbone's video-text similarity;
- the method's learned per-state signals (`RewardMethod.state_signals`; MVR: f^MVR = f(s)), trajectory means;
- r^M: the shaped reward the agent learns from, per transition (`runtime.shaping.Shaping.per_transition`:
  eq. (8), or the method's batch reward), trajectory mean; and r_VLM itself;
- success: the final step's flag, or return >= the task's success bar where it has none (humanoid);
- r_task: the return (the trajectory mean gives the same correlations when episodes have equal length);
- corr(f^VLM, r_task) over its own segments (segment score vs mean task reward over the segment's steps).

Outputs: the three tables (``tab:reward_correlation_app``, ``tab:vlm_reward_quality_app``,
``tab:vlm_corr_appendix``) as Markdown and LaTeX, the per-trajectory numbers, and the |r_VLM| decay curve
(mean |r_VLM| over the last 100 steps of successful episodes, over training) from the run's history.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from harness.trained import TrainedRun, load_trained
from methods.base import Episode, Segment
from methods.common import pearson
from runtime.evaluation import LAST_STEPS, Rollout
from runtime.runs import RunDir, RunDirError, atomic_write_json, atomic_write_text
from runtime.shaping import Shaping

Log = Callable[[str], Any]
MIN_SEGMENTS = 3
"""A trajectory's own corr(f^VLM, r_task) needs at least this many segments (else it is undefined)."""
HISTORY_COLUMN = "r_vlm_abs_last100_success"
"""eval.csv's column of the decay statistic (written by every evaluation since this command exists)."""
PROXY_COLUMN = "fresh_abs_r_vlm"
"""An updates.csv column some methods write: mean |r_VLM| over all steps of fresh training episodes (a proxy)."""


# ------------------------------------------------------------------------------------------ per trajectory


@dataclass
class Trajectory:
    """One analysed episode."""

    episode: int
    length: int
    task_return: float
    task_mean: float
    success: float
    """1.0 or 0.0 (see the module docstring)."""
    f_vlm: float
    """Mean segment score over segments and views (nan: too short for one segment)."""
    r_vlm_mean: float
    shaped_mean: float
    abs_r_vlm_last: float
    """Mean |r_VLM| over the last `LAST_STEPS` steps."""
    segment_corr: float
    """Pearson over its segments of (mean score over views, mean task reward over the segment's steps); nan
    with fewer than `MIN_SEGMENTS` segments or a constant series."""
    n_segments: int
    signals: dict[str, float] = field(default_factory=dict)
    """Symbol -> trajectory mean of the method's learned signal."""


def segment_series(segments: Sequence[Segment], task_rewards: np.ndarray, length: int) -> tuple[np.ndarray, ...]:
    """(starts, score averaged over views, mean task reward over ``[start, start + length)``) per segment start.

    ``length`` 0: each segment spans the whole episode."""
    starts = np.array(sorted({s.start for s in segments}), np.int64)
    scores = np.array([np.mean([s.score for s in segments if s.start == t]) for t in starts], np.float64)
    span = length or len(task_rewards)
    r = np.asarray(task_rewards, np.float64)
    task = np.array([r[t : t + span].mean() for t in starts], np.float64)
    return starts, scores, task


def trajectory(index: int, ep: Rollout, segments: Sequence[Segment], r_vlm: np.ndarray, shaped: np.ndarray,
               signals: dict[str, np.ndarray], segment_length: int, success_bar: float | None) -> Trajectory:
    """The per-trajectory numbers of one episode (see `Trajectory`)."""
    _, scores, task = segment_series(segments, ep.task_rewards, segment_length)
    r = np.asarray(r_vlm, np.float64)
    return Trajectory(
        episode=index, length=ep.length, task_return=float(ep.task_return),
        task_mean=float(np.mean(np.asarray(ep.task_rewards, np.float64))),
        success=float(ep.succeeded(success_bar)),
        f_vlm=float(np.mean([s.score for s in segments])) if segments else math.nan,
        r_vlm_mean=float(r.mean()), shaped_mean=float(np.mean(np.asarray(shaped, np.float64))),
        abs_r_vlm_last=float(np.abs(r[-LAST_STEPS:]).mean()),
        segment_corr=pearson(list(scores), list(task)) if len(scores) >= MIN_SEGMENTS else math.nan,
        n_segments=len(scores),
        signals={k: float(np.mean(np.asarray(v, np.float64))) for k, v in signals.items()},
    )


def corr(x: Sequence[float], y: Sequence[float]) -> float:
    """Pearson's r over the pairs where both are finite (nan for fewer than 3 pairs or a constant series)."""
    a, b = np.asarray(x, np.float64), np.asarray(y, np.float64)
    keep = np.isfinite(a) & np.isfinite(b)
    return pearson(list(a[keep]), list(b[keep]))


# ------------------------------------------------------------------------------------------ one run's summary


@dataclass
class RunAnalysis:
    """Everything ``harness analyze`` found for one run."""

    label: str
    backbone: str
    method: str
    method_title: str
    step: int
    checkpoint: str
    success_rule: str
    signal_titles: dict[str, str]
    """Symbol -> title of the method's learned signals (MVR: f -> Learned relevance)."""
    trajectories: list[Trajectory]
    history: list[tuple[int, float]] = field(default_factory=list)
    """(step, mean |r_VLM| over the last 100 steps of successful episodes) over training."""
    history_source: str = ""

    def column(self, name: str) -> list[float]:
        if name.startswith("signal:"):
            return [t.signals.get(name[7:], math.nan) for t in self.trajectories]
        return [float(getattr(t, name)) for t in self.trajectories]

    def correlations(self) -> dict[str, dict[str, float]]:
        """Signal -> {success, return, task_mean}: trajectory-level Pearson correlations."""
        out = {}
        names = ["f_vlm", *(f"signal:{k}" for k in self.signal_titles), "shaped_mean", "r_vlm_mean"]
        for n in names:
            x = self.column(n)
            out[n] = {"success": corr(x, self.column("success")), "return": corr(x, self.column("task_return")),
                      "task_mean": corr(x, self.column("task_mean"))}
        return out

    def negative_fraction(self) -> tuple[float, int]:
        """(fraction of trajectories whose own corr(f^VLM, r_task) < 0, how many have it defined)."""
        c = np.array(self.column("segment_corr"))
        c = c[np.isfinite(c)]
        return (float(np.mean(c < 0)) if len(c) else math.nan), len(c)

    def abs_r_vlm_success(self) -> float:
        """Mean over successful trajectories of their mean |r_VLM| in the last 100 steps (nan: none succeeded)."""
        v = [t.abs_r_vlm_last for t in self.trajectories if t.success]
        return float(np.mean(v)) if v else math.nan

    def decay_ratio(self) -> float:
        """The history's last value over its first positive one (the paper: about 0.23); nan without two points."""
        vals = [v for _, v in self.history if math.isfinite(v)]
        first = next((v for v in vals if v > 0), None)
        return vals[-1] / first if first and len(vals) >= 2 else math.nan

    def summary(self) -> dict[str, Any]:
        frac, n_defined = self.negative_fraction()
        return {
            "run": self.label, "backbone": self.backbone, "method": self.method, "checkpoint": self.checkpoint,
            "step": self.step, "episodes": len(self.trajectories), "success_rule": self.success_rule,
            "success_rate": float(np.mean(self.column("success"))) if self.trajectories else math.nan,
            "return_mean": float(np.mean(self.column("task_return"))) if self.trajectories else math.nan,
            "filmed": sum(t.n_segments > 0 for t in self.trajectories),
            "correlations": self.correlations(), "negative_fraction": frac, "negative_defined": n_defined,
            "abs_r_vlm_last100_success": self.abs_r_vlm_success(),
            "history": [list(p) for p in self.history], "history_source": self.history_source,
            "decay_ratio": self.decay_ratio(), "signals": self.signal_titles,
        }


def read_history(path: Path) -> tuple[list[tuple[int, float]], str]:
    """The decay statistic over training: eval.csv's column, else the updates.csv proxy, else nothing."""
    run = RunDir(path)
    try:
        rows = [(int(r["step"]), r[HISTORY_COLUMN]) for r in run.read_eval() if HISTORY_COLUMN in r]
        if rows:
            return rows, f"eval.csv {HISTORY_COLUMN} (the evaluation episodes at each evaluation)"
        rows = [(int(r["step"]), r[PROXY_COLUMN]) for r in run.read_updates() if PROXY_COLUMN in r]
    except RunDirError:
        return [], "none (eval.csv or updates.csv is damaged)"
    if rows:
        return rows, (f"updates.csv {PROXY_COLUMN}: a proxy (all steps of every fresh training episode, successful "
                      f"or not); runs evaluated since `harness analyze` exists record eval.csv {HISTORY_COLUMN}")
    return [], (f"none: eval.csv has no {HISTORY_COLUMN} column (a run from before it existed, or no evaluation "
                "had a successful episode)")


def analyze_run(trained: TrainedRun, episodes: int, log: Log = print) -> RunAnalysis:
    """Roll out ``episodes`` episodes, film and score them all, and collect the per-trajectory numbers."""
    if trained.scorer is None:
        raise RunDirError(f"method {trained.cfg.method!r} has no backbone: there is no VLM signal to analyze")
    method, scorer = trained.method, trained.scorer
    views = method.camera_views()
    if not views:
        raise RunDirError(f"method {trained.cfg.method!r} names no camera views (RewardMethod.camera_views)")
    shaping = Shaping(method)
    titles: dict[str, str] = {}
    trajs = []
    every = max(1, episodes // 10)
    for i, ep in enumerate(trained.rollouts(episodes)):
        episode = Episode(index=i, env_rank=0, observations=ep.observations, task_rewards=ep.task_rewards,
                          successes=ep.successes, physics=ep.physics, scene=ep.scene, end_step=trained.step)
        segments = scorer.score_episode(episode, views)
        next_obs = np.concatenate([ep.observations[1:], ep.final_observation[None]])
        r_vlm, shaped = shaping.per_transition(ep.observations, next_obs, ep.task_rewards, ep.successes)
        signals = {}
        for s in method.state_signals(ep.observations):
            titles[s.symbol] = s.title
            signals[s.symbol] = s.values
        trajs.append(trajectory(i, ep, segments, r_vlm, shaped, signals, method.segment_length,
                                trained.success_bar))
        if i == 0 or (i + 1) % every == 0 or i + 1 == episodes:
            t = trajs[-1]
            log(f"[analyze] {i + 1}/{episodes} episodes (last: return {t.task_return:.1f}, success {t.success:.0f}, "
                f"{t.n_segments} segments x {len(views)} views)")
    history, source = read_history(trained.path)
    bar = trained.success_bar
    rule = f"return >= {bar:g} (the task's success bar)" if bar is not None else "info['success'] at the final step"
    return RunAnalysis(trained.label, scorer.backbone.display_name, trained.cfg.method, trained.method_title,
                       trained.step, trained.checkpoint.name, rule, titles, trajs, history, source)


# ------------------------------------------------------------------------------------------ tables


def _num(v: float, pct: bool = False) -> str:
    if not math.isfinite(v):
        return "n/a"
    return f"{100 * v:.0f}%" if pct else f"{v:.2f}"


_TEX = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "_": r"\_", "#": r"\#", "$": r"\$", "{": r"\{",
        "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}"}


def _tex(text: str) -> str:
    """``text`` with LaTeX's special characters escaped."""
    return "".join(_TEX.get(c, c) for c in text)


def _sym(symbol: str, sup: str, latex: bool) -> str:
    return f"${symbol}^{{\\text{{{_tex(sup)}}}}}$" if latex else f"{symbol}^{sup}"


def _tabular(header: list[str], rows: list[list[str]], caption: str, label: str) -> str:
    cols = "l" + "c" * (len(header) - 1)
    body = [" & ".join(r) + r" \\" for r in rows]
    return "\n".join([r"\begin{table}[h]", r"\scriptsize", r"\centering", f"\\caption{{{caption}}}",
                      f"\\label{{{label}}}", f"\\begin{{tabular}}{{{cols}}}", r"\toprule",
                      " & ".join(f"\\textbf{{{h}}}" if not h.startswith("$") else h for h in header) + r" \\",
                      r"\midrule", *body, r"\bottomrule", r"\end{tabular}", r"\end{table}", ""])


def _markdown(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(["---"] + [":---:"] * (len(header) - 1)) + "|"]
    return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in rows]) + "\n"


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
        rows.append([_tex(label) if latex else label, _num(c["f_vlm"]["return"]), _num(frac, pct=True).replace(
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
        rows.append([_tex(label) if latex else label, _num(c["f_vlm"]["success"]),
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
                _markdown(*correlation_table(r, latex=False)),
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
            "(tab:vlm_reward_quality_app):", "", _markdown(*quality_table(runs, latex=False)),
            "Correlation with success (tab:vlm_corr_appendix):", "", _markdown(*success_table(runs, latex=False))]
    return "\n".join(out)


def latex_tables(runs: Sequence[RunAnalysis]) -> dict[str, str]:
    """File name -> LaTeX of the three tables (booktabs, the paper's layout)."""
    parts = []
    for r in runs:
        header, rows = correlation_table(r, latex=True)
        parts.append(_tabular(header, rows, f"\\textbf{{Reward-signal correlations ({_tex(r.label)}).}}",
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


def analyze(paths: Sequence[Path], episodes: int = 100, checkpoint: str | None = None, out: Path | None = None,
            log: Log = print) -> tuple[list[RunAnalysis], list[Path]]:
    """``harness analyze``: analyse each run directory and write the outputs (default ``<run>/analysis/``)."""
    if out is None:
        if len(paths) > 1:
            raise RunDirError("several runs need --out DIR (where their combined tables go)")
        out = Path(paths[0]) / "analysis"
    results = []
    for p in paths:
        trained = load_trained(Path(p), checkpoint, require_backbone=True, log=log)
        try:
            log(f"[analyze] {trained.label}: checkpoint {trained.checkpoint.name}/ (step {trained.step:,}), "
                f"{episodes} episodes, backbone {trained.scorer.backbone.display_name}")
            results.append(analyze_run(trained, episodes, log))
        finally:
            trained.close()
    return results, write_outputs(results, Path(out))
