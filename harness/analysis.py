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

This module rolls out and scores the episodes; what is measured per trajectory and per run is
`harness.analysis_results`, the files written are `harness.analysis_report`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from core.stats import pearson
from harness.analysis_report import latex_tables, markdown_report, write_outputs
from harness.analysis_results import MIN_SEGMENTS, RunAnalysis, Trajectory
from harness.trained import TrainedRun, load_trained
from methods.base import Episode, Segment
from runtime.evaluation import LAST_STEPS, Rollout
from runtime.runs import RunDir, RunDirError
from runtime.shaping import Shaping

__all__ = ["RunAnalysis", "Trajectory", "analyze", "analyze_run", "latex_tables", "markdown_report", "read_history",
           "segment_series", "trajectory", "write_outputs"]

Log = Callable[[str], Any]
HISTORY_COLUMN = "r_vlm_abs_last100_success"
"""eval.csv's column of the decay statistic (every evaluation writes it)."""
PROXY_COLUMN = "fresh_abs_r_vlm"
"""An updates.csv column some methods write: mean |r_VLM| over all steps of fresh training episodes (a proxy)."""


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
    assert method.filming is not None  # the scorer is built from it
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
        trajs.append(trajectory(i, ep, segments, r_vlm, shaped, signals, method.filming.segment_length,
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
        assert trained.scorer is not None  # require_backbone
        try:
            log(f"[analyze] {trained.label}: checkpoint {trained.checkpoint.name}/ (step {trained.step:,}), "
                f"{episodes} episodes, backbone {trained.scorer.backbone.display_name}")
            results.append(analyze_run(trained, episodes, log))
        finally:
            trained.close()
    return results, write_outputs(results, Path(out))
