"""The probe's outputs: one table of every signal, view and task (Markdown, LaTeX, CSV), one table of each
behaviour's mean score, one PNG of score against progress per task, and the summary line."""

from __future__ import annotations

import json
import math
import textwrap
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path

import numpy as np

from harness.probe.amplitude import Amplitude
from harness.probe.scoring import ALL_VIEWS, Signal, SignalRow
from harness.probe.sets import ProbeSet
from reports.tabular import SimpleTable
from runtime.runs.io import atomic_write_text

HEADER = ["task", "signal", "view", "episodes", "successes", "Spearman (progress)", "Spearman (return)",
          "AUROC (success)", "pairs like progress", "per-step r (progress)", "mean score", "view spread"]
FORMATS = ("md", "latex", "csv")


def _f(x: float, digits: int = 3) -> str:
    return "–" if not math.isfinite(x) else f"{x:.{digits}f}"


def headline(rows: Sequence[SignalRow]) -> list[SignalRow]:
    """Per task, the row a summary quotes: the raw signal ψ over all its views (its only view when one)."""
    out: dict[str, SignalRow] = {}
    for r in rows:
        if r.signal != "ψ":
            continue
        if r.task not in out or r.view == ALL_VIEWS:
            out[r.task] = r
    return list(out.values())


def summary_line(rows: Sequence[SignalRow], what: str) -> str:
    """One line: the mean over tasks of the headline rows' Spearman, AUROC and pair agreement."""
    head = headline(rows)
    if not head:
        return f"probe {what}: no ψ rows"

    def m(name: str) -> str:
        v = [getattr(r, name) for r in head if math.isfinite(getattr(r, name))]
        return _f(float(np.mean(v))) if v else "–"

    n = len(head)
    return (f"probe {what}: {n} task{'s' * (n != 1)}, ψ ({head[0].view if n == 1 else 'all views'}): "
            f"Spearman(progress) {m('spearman_progress')}, AUROC(success) {m('auroc')}, "
            f"pairs {m('pairs')}, per-step r {m('step_corr')}" + (" (means over tasks)" if n > 1 else ""))


def signal_table(rows: Sequence[SignalRow], caption: str = "") -> SimpleTable:
    body = [[r.task, r.signal, r.view, str(r.episodes), str(r.successes), _f(r.spearman_progress),
             _f(r.spearman_return), _f(r.auroc), _f(r.pairs), _f(r.step_corr), _f(r.mean_score),
             _f(r.view_spread)] for r in rows]
    notes = ["Spearman over episodes of the episode score (the mean of its step scores) against the episode's "
             "mean oracle progress and its dense task return; AUROC: success (the final step's flag) against "
             "failure; pairs: the fraction of episode pairs (progress differing by > 0.02) the score orders like "
             "progress; per-step r: Pearson of each scored step's score with its oracle progress; view spread: "
             "max - min over views of the mean score (view bias). –: undefined (e.g. no successes)."]
    return SimpleTable("probe", list(HEADER), body, notes, caption)


def behaviour_table(rows: Sequence[SignalRow]) -> SimpleTable:
    kinds = list(dict.fromkeys(k for r in rows for k in r.by_behaviour))
    body = [[r.task, r.signal, r.view, *(_f(r.by_behaviour.get(k, math.nan)) for k in kinds)] for r in rows]
    return SimpleTable("probe_behaviours", ["task", "signal", "view", *kinds], body,
                       ["mean episode score of each behaviour of the probe set"])


def ground_truth_table(sets: Sequence[ProbeSet]) -> SimpleTable:
    """Per task and behaviour: episodes, success rate, mean progress and mean return (the probe set itself)."""
    body = []
    for s in sets:
        for b in s.behaviours():
            eps = [e for e in s.episodes if e.behaviour == b]
            body.append([s.task, b, str(len(eps)), _f(float(np.mean([e.success for e in eps])), 2),
                         _f(float(np.mean([e.mean_progress for e in eps]))),
                         _f(float(np.mean([e.task_return for e in eps])), 1)])
    by_note: dict[str, list[str]] = {}
    for s in sets:
        for n in s.notes:
            by_note.setdefault(n, []).append(s.task)
    notes = [f"{', '.join(where)}: {n}" for n, where in by_note.items()]
    return SimpleTable("probe_sets", ["task", "behaviour", "episodes", "success", "mean progress", "return"], body,
                       notes)


AMPLITUDE_HEADER = ["task", "form", "weight", "random", "success", "spread", "sd", "Spearman (progress)", "fitted"]


def amplitude_table(amps: Sequence[Amplitude], caption: str = "") -> SimpleTable:
    """Per task: the reward term the method hands the agent on random and on successful probe states."""
    body = [[a.task, a.form, _f(a.weight, 2), _f(a.low, 4), _f(a.high, 4), _f(a.spread, 4), _f(a.spread_std, 4),
             _f(a.spearman_progress, 2), "yes" if a.fitted else "no"] for a in amps]
    notes = ["The term the agent receives, in reward units: weight * reward(s_t) per step (per episode: the final "
             "transition's bonus), averaged over the steps of the random-action episodes and of the successful "
             "ones (where none succeeds: the behaviour of the highest mean progress); spread = success - random; "
             "sd over every probe step. fitted: the method fitted its reward on the probe set as training would. "
             + " ".join(sorted({a.note for a in amps if a.note}))]
    return SimpleTable("probe_amplitude", list(AMPLITUDE_HEADER), body, notes, caption)


def plot_task(probe: ProbeSet, signals: Sequence[Signal], path: Path, title: str) -> Path:
    """Episode score against mean progress, one colour per view (filled: success), one panel per signal."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(dict.fromkeys(s.name for s in signals))
    fig, axes = plt.subplots(1, len(names), figsize=(max(6.0, 4.2 * len(names)), 3.8), squeeze=False)
    progress = np.array([e.mean_progress for e in probe.episodes])
    success = np.array([e.success for e in probe.episodes])
    for ax, name in zip(axes[0], names, strict=True):
        for k, s in enumerate(s for s in signals if s.name == name):
            colour = f"C{k % 10}"
            ax.scatter(progress[~success], s.episode_scores[~success], facecolors="none", edgecolors=colour, s=22,
                       label=s.view)
            ax.scatter(progress[success], s.episode_scores[success], color=colour, s=22)
        ax.set_xlabel("episode mean progress (oracle)")
        ax.set_ylabel(f"episode score {name}")
        ax.legend(fontsize=7, loc="best")
    fig.suptitle(textwrap.fill(f"{title} (filled: success)", 90), fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write(out: Path, rows: Sequence[SignalRow], sets: Sequence[ProbeSet], summary: str, meta: dict,
          formats: Sequence[str] = FORMATS, caption: str = "", amplitudes: Sequence[Amplitude] = ()) -> list[Path]:
    """The tables in each format, ``probe.json`` (every number) and ``summary.txt``; the files written."""
    out.mkdir(parents=True, exist_ok=True)
    written = []
    tables = [signal_table(rows, caption), behaviour_table(rows), ground_truth_table(sets)]
    if amplitudes:
        tables.append(amplitude_table(amplitudes, caption))
    for table in tables:
        for fmt in formats:
            ext, text = {"md": (".md", table.to_markdown), "latex": (".tex", table.to_latex),
                         "csv": (".csv", table.to_csv)}[fmt]
            path = out / f"{table.name}{ext}"
            atomic_write_text(path, text())
            written.append(path)
    data = _finite({**meta, "summary": summary, "rows": [asdict(r) for r in rows],
                    "amplitude": [{**asdict(a), "spread": a.spread} for a in amplitudes]})
    atomic_write_text(out / "probe.json", json.dumps(data, indent=1, allow_nan=False) + "\n")
    atomic_write_text(out / "summary.txt", summary + "\n")
    return [*written, out / "probe.json", out / "summary.txt"]


def _finite(x: object) -> object:
    """JSON-ready: numpy scalars as numbers, nan and inf as null (undefined)."""
    if isinstance(x, dict):
        return {str(k): _finite(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_finite(v) for v in x]
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x
