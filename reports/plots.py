"""Report figures: learning curves, performance profiles, aggregate intervals and MVR-normalised ablation bars.

Figures are drawn on matplotlib's Agg canvas directly (no pyplot, no global backend switch), so reports
work headless and do not disturb other matplotlib users in the process. Each function writes one figure
in every requested format (``png``, ``pdf``) and returns the paths.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.artist import Artist
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from core.stats import Interval

PLOT_FORMATS = ("png", "pdf")


def _save(fig: Figure, out_base: Path, formats: Sequence[str]) -> list[Path]:
    bad = [f for f in formats if f not in PLOT_FORMATS]
    if bad:
        raise ValueError(f"unknown plot format(s) {', '.join(bad)}; valid: {', '.join(PLOT_FORMATS)}")
    FigureCanvasAgg(fig)
    out_base.parent.mkdir(parents=True, exist_ok=True)
    paths = []
    for fmt in formats:
        path = out_base.with_name(f"{out_base.name}.{fmt}")
        fig.savefig(path, format=fmt, dpi=150, bbox_inches="tight")
        paths.append(path)
    return paths


def _footnotes(fig: Figure, lines: Sequence[str]) -> None:
    """The legend lines of marked curves or rows, in small type under the figure."""
    if lines:
        fig.text(0.01, -0.01, "\n".join(lines), ha="left", va="top", fontsize=7, wrap=True)


def _grid(n: int, max_cols: int = 5) -> tuple[int, int]:
    cols = min(n, max_cols)
    return math.ceil(n / cols), cols


CurveSeries = Mapping[str, tuple[np.ndarray, np.ndarray]]
"""``title -> (steps[S], values[seeds, S])`` for one task."""


def plot_learning_curves(
    curves: Mapping[str, CurveSeries],
    out_base: Path,
    formats: Sequence[str] = ("png",),
    ylabel: str = "return",
    bars: Mapping[str, float | None] | None = None,
    suptitle: str = "",
    footnotes: Sequence[str] = (),
) -> list[Path]:
    """One panel per task: mean over seeds per method with a ± std band; dashed success bar where known.

    A method keeps one colour in every panel and the legend lists every method of any panel; ``footnotes``
    (the legend lines of marked curves) are printed under the panels."""
    tasks = list(curves)
    if not tasks:
        return []
    colours = {title: f"C{i}" for i, title in enumerate(dict.fromkeys(t for c in curves.values() for t in c))}
    rows, cols = _grid(len(tasks))
    fig = Figure(figsize=(3.4 * cols, 2.6 * rows))
    axes = fig.subplots(rows, cols, squeeze=False)
    for ax in axes.flat[len(tasks):]:
        ax.set_visible(False)
    for ax, task in zip(axes.flat, tasks, strict=False):
        for title, (steps, values) in curves[task].items():
            with warnings.catch_warnings():  # steps no seed reached: mean of an empty slice
                warnings.simplefilter("ignore", RuntimeWarning)
                mean = np.nanmean(values, axis=0)
                std = np.nanstd(values, axis=0)
            (line,) = ax.plot(steps, mean, label=title, lw=1.5, marker="o" if len(steps) < 5 else None, ms=3,
                              color=colours[title])
            if values.shape[0] > 1:
                ax.fill_between(steps, mean - std, mean + std, color=line.get_color(), alpha=0.2, lw=0)
        bar = (bars or {}).get(task)
        if bar is not None:
            ax.axhline(bar, color="0.4", ls="--", lw=0.8)
        ax.set_title(task, fontsize=9)
        ax.set_xlabel("env steps", fontsize=8)
        ax.set_ylabel(ylabel, fontsize=8)
        ax.tick_params(labelsize=7)
    legend: dict[str, Artist] = {}
    for ax in axes.flat[:len(tasks)]:
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            legend.setdefault(label, handle)
    labels = list(legend)
    fig.legend(list(legend.values()), labels, loc="upper center", ncol=min(len(labels), 6), fontsize=8,
               bbox_to_anchor=(0.5, 1.0 + 0.04 / rows))
    if suptitle:
        fig.suptitle(suptitle, y=1.0 + 0.1 / rows, fontsize=10)
    fig.tight_layout()
    _footnotes(fig, footnotes)
    return _save(fig, out_base, formats)


def plot_performance_profiles(
    profiles: Mapping[str, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]],
    out_base: Path,
    formats: Sequence[str] = ("png",),
    title: str = "",
    xlabel: str = "normalised score",
    footnotes: Sequence[str] = (),
) -> list[Path]:
    """Fraction of runs with normalised score > tau per method, with its bootstrap band: ``(taus, p, lo, hi)``."""
    if not profiles:
        return []
    fig = Figure(figsize=(4.5, 3.2))
    ax = fig.subplots()
    for name, (taus, p, lo, hi) in profiles.items():
        (line,) = ax.plot(taus, p, label=name, lw=1.5)
        ax.fill_between(taus, lo, hi, color=line.get_color(), alpha=0.2, lw=0)
    ax.set_xlabel(f"{xlabel} $\\tau$")
    ax.set_ylabel(r"fraction of runs with score $> \tau$")
    ax.set_ylim(-0.02, 1.02)
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title, fontsize=10)
    fig.tight_layout()
    _footnotes(fig, footnotes)
    return _save(fig, out_base, formats)


AGGREGATE_TITLES = {"iqm": "IQM", "mean": "Mean", "median": "Median", "optimality_gap": "Optimality gap"}


def plot_aggregates(
    intervals: Mapping[str, Mapping[str, Interval]],
    out_base: Path,
    formats: Sequence[str] = ("png",),
    title: str = "",
    xlabel: str = "normalised score",
    footnotes: Sequence[str] = (),
) -> list[Path]:
    """rliable-style interval plot: one panel per aggregate, one horizontal 95 % interval per method."""
    if not intervals:
        return []
    names = list(intervals)
    metrics = list(next(iter(intervals.values())))
    fig = Figure(figsize=(3.0 * len(metrics), max(2.0, 0.8 + 0.45 * len(names))))
    axes = fig.subplots(1, len(metrics), squeeze=False)[0]
    colors = [f"C{i}" for i in range(len(names))]
    for ax, metric in zip(axes, metrics, strict=True):
        for i, name in enumerate(names):
            iv = intervals[name][metric]
            ax.barh(i, iv.high - iv.low, left=iv.low, height=0.6, color=colors[i], alpha=0.6)
            ax.plot([iv.point, iv.point], [i - 0.3, i + 0.3], color="k", lw=1.5)
        ax.set_yticks(range(len(names)))
        ax.set_yticklabels(names if ax is axes[0] else [], fontsize=8)
        ax.set_title(AGGREGATE_TITLES.get(metric, metric), fontsize=9)
        ax.set_xlabel(xlabel, fontsize=8)
        ax.tick_params(labelsize=7)
        ax.invert_yaxis()
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    _footnotes(fig, footnotes)
    return _save(fig, out_base, formats)


def plot_ablation(
    normalised: Mapping[str, Mapping[str, tuple[float, float | None]]],
    out_base: Path,
    formats: Sequence[str] = ("png",),
    base_title: str = "MVR",
    title: str = "",
) -> list[Path]:
    """Grouped bars per task: each variant's mean divided by the base method's mean (1 = as good as MVR)."""
    tasks = [t for t, row in normalised.items() if row]
    if not tasks:
        return []
    variants = sorted({v for t in tasks for v in normalised[t]})
    width = 0.8 / max(len(variants), 1)
    fig = Figure(figsize=(max(4.0, 1.2 * len(tasks) + 1.5), 3.2))
    ax = fig.subplots()
    x = np.arange(len(tasks))
    for i, v in enumerate(variants):
        vals = [normalised[t].get(v, (np.nan, None))[0] for t in tasks]
        errs = [normalised[t].get(v, (np.nan, None))[1] for t in tasks]
        yerr = None if all(e is None for e in errs) else [np.nan if e is None else e for e in errs]
        ax.bar(x - 0.4 + width * (i + 0.5), vals, width, yerr=yerr, capsize=2, label=v)
    ax.axhline(1.0, color="k", ls="--", lw=0.8)
    ax.set_xticks(x)
    ax.set_xticklabels(tasks, fontsize=8)
    ax.set_ylabel(f"score / {base_title} score", fontsize=8)
    ax.legend(fontsize=7, ncol=min(len(variants), 4))
    if title:
        ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return _save(fig, out_base, formats)
