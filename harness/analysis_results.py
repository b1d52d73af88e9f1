"""What ``harness analyze`` measures: one analysed episode (`Trajectory`) and one run's analysis (`RunAnalysis`)
with the trajectory-level correlations, the negatively correlated fraction and the |r_VLM| decay drawn from them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from core.stats import pearson

MIN_SEGMENTS = 3
"""A trajectory's own corr(f^VLM, r_task) needs at least this many segments (else it is undefined)."""


@dataclass
class Trajectory:
    """One analysed episode."""

    episode: int
    length: int
    task_return: float
    task_mean: float
    success: float
    """1.0 or 0.0 (see `harness.analysis`: the final step's flag, or return >= the success bar)."""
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


def corr(x: Sequence[float], y: Sequence[float]) -> float:
    """Pearson's r over the pairs where both are finite (nan for fewer than 3 pairs or a constant series)."""
    a, b = np.asarray(x, np.float64), np.asarray(y, np.float64)
    keep = np.isfinite(a) & np.isfinite(b)
    return pearson(list(a[keep]), list(b[keep]))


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
