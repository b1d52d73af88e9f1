"""The amplitude a method hands the agent: its reward term on a probe set, in reward units, before any RL.

A rank metric says whether a signal orders episodes; it cannot say whether the agent will feel it. A method whose
reward spreads a thousandth of a unit a step between random and successful states is inert however well it ranks
them (MVR at the paper-literal calibration with a real VLM's cosines). So the probe feeds the scored probe
episodes to a fresh method exactly as training would (``on_episode``, ``on_segments``, then one ``update``, which
fits its learned reward: MVR's f and D_ref, VLM-RM's state model, RoboCLIP's bonus), and measures the term the
agent would receive: ``weight * reward(s_t)`` per step, or the episode bonus. A trained run's method (``--checkpoint``)
is measured as it is, without a refit.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from core.stats import spearman
from harness.probe.scoring import episode_record
from harness.probe.sets import ProbeEpisode, ProbeSet
from methods.base import RewardMethod, Segment


@dataclass
class Amplitude:
    """A method's reward term on one task's probe set, in the units the agent receives it."""

    task: str
    form: str
    """``per step`` (weight * reward(s_t) on every transition), ``per episode`` (a bonus on the final transition)
    or ``per sampled batch`` (learned with the agent: not measured here)."""
    weight: float
    """The weight w of a per-step term (nan for a bonus, whose weight is the method's own inside it)."""
    high: float = math.nan
    """Mean term over the successful episodes' steps (per episode: their mean bonus)."""
    low: float = math.nan
    """Mean term over the random-action episodes' steps (per episode: their mean bonus)."""
    spread_std: float = math.nan
    """Standard deviation of the term over every probe step (per episode: over episodes)."""
    spearman_progress: float = math.nan
    """Spearman over episodes of the episode's mean term against its mean oracle progress."""
    fitted: bool = False
    """Whether the method fitted its reward on the probe set (False: never fitted, or a trained run as is)."""
    seconds: float = 0.0
    """Wall-clock seconds of feeding and fitting."""
    note: str = ""
    high_label: str = "success"
    low_label: str = "random"

    @property
    def spread(self) -> float:
        """high - low: how much more a successful state earns than a random one."""
        return self.high - self.low

    def line(self) -> str:
        """One printed line: the term's level on random and successful states and their spread."""
        if self.form == "per sampled batch" or not math.isfinite(self.spread):
            return f"[probe] {self.task}: amplitude {self.form}: {self.note or 'not measured'}"
        how = "fitted on the probe set" if self.fitted else "as trained" if not self.note else self.note
        weight = f"weight {self.weight:g}; " if math.isfinite(self.weight) else ""
        return (f"[probe] {self.task}: amplitude {self.form}: {self.low:+.4f} ({self.low_label}) -> "
                f"{self.high:+.4f} ({self.high_label}), spread {self.spread:+.4f} (sd {self.spread_std:.4f}, "
                f"Spearman(progress) {self.spearman_progress:.2f}; {weight}{how})")


def _groups(episodes: Sequence[ProbeEpisode]) -> tuple[np.ndarray, np.ndarray, str]:
    """Masks of the high group (successful episodes; else the behaviour of the highest mean progress) and of the
    random-action episodes, with the high group's label."""
    success = np.array([e.success for e in episodes])
    if success.any():
        return success, np.array([e.kind == "random" for e in episodes]), "success"
    means: dict[str, list[float]] = {}
    for e in episodes:
        means.setdefault(e.behaviour, []).append(e.mean_progress)
    best = max(means, key=lambda b: np.nanmean(means[b]) if np.isfinite(means[b]).any() else -np.inf)
    return (np.array([e.behaviour == best for e in episodes]), np.array([e.kind == "random" for e in episodes]),
            best)


def amplitude(probe: ProbeSet, method: RewardMethod, segments: Sequence[list[Segment]] | None,
              update_step: int | None) -> Amplitude:
    """The reward term ``method`` hands the agent on ``probe``.

    ``segments``: each episode's scored segments (every probed view); with them the probe episodes are fed to the
    method as training feeds it and the method is updated once at ``update_step`` (its next refit step); None:
    the method is measured as it is (a trained run)."""
    shape = method.shape
    eps = probe.episodes
    t0 = time.perf_counter()
    if shape.sample_time:
        return Amplitude(probe.task, "per sampled batch", math.nan,
                         note="the reward is learned with the agent (sample-time projection heads); no fit without RL")
    bonuses = np.full(len(eps), math.nan)
    fed = segments is not None
    if segments is not None:
        for i, (ep, segs) in enumerate(zip(eps, segments, strict=True)):
            record = episode_record(ep, i)
            method.on_episode(record)
            if segs:
                method.on_segments(record, list(segs))
            if shape.episode_bonus:
                bonuses[i] = method.episode_bonus(record)
        if update_step is not None:
            method.update(update_step)
    high, low, label = _groups(eps)
    progress = np.array([e.mean_progress for e in eps])
    seconds = time.perf_counter() - t0
    if shape.per_step:
        per_ep = [shape.weight * np.asarray(method.reward(np.asarray(e.observations, np.float32)), np.float64)
                  for e in eps]
        allsteps = np.concatenate(per_ep) if per_ep else np.zeros(0)
        means = np.array([float(r.mean()) for r in per_ep])

        def level(mask: np.ndarray) -> float:
            chosen = [r for r, m in zip(per_ep, mask, strict=True) if m]
            return float(np.concatenate(chosen).mean()) if chosen else math.nan

        fitted = fed and bool(np.any(allsteps != 0))
        note = "" if fitted or not fed else "the method did not fit a reward on the probe set (too few segments?)"
        return Amplitude(probe.task, "per step", shape.weight, level(high), level(low), float(allsteps.std()),
                         spearman(means, progress), fitted, seconds, note, label)
    if shape.episode_bonus and fed:
        ok = np.isfinite(bonuses)
        return Amplitude(probe.task, "per episode", math.nan,
                         float(np.nanmean(bonuses[high & ok])) if (high & ok).any() else math.nan,
                         float(np.nanmean(bonuses[low & ok])) if (low & ok).any() else math.nan,
                         float(np.nanstd(bonuses[ok])) if ok.any() else math.nan,
                         spearman(bonuses[ok], progress[ok]), True, seconds,
                         "one bonus on the final transition", label)
    return Amplitude(probe.task, "none", shape.weight, note="the method adds no VLM term the probe can measure")
