"""``harness probe``: score a method's signal on every task's probe set and measure it against the ground truth.

A fresh method is built from the run config the flags resolve (``--method``, ``--backbone``, ``--set``), exactly
as `harness run` would build it; with ``--checkpoint RUN_DIR`` the trained run's own config, method state and
backbone are used instead, and its learned signals are measured beside ψ.
"""

from __future__ import annotations

import copy
import os
import time
import zlib
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import tasks as task_registry
from core.config import ConfigError
from core.state_io import save_tree
from harness.probe.amplitude import Amplitude, amplitude
from harness.probe.report import summary_line
from harness.probe.scoring import Signal, SignalRow, film, learned, measure_all
from harness.probe.sets import ProbeRecipe, ProbeSet, cache_path, default_recipe, probe_set
from methods import METHODS
from runtime.config import RunConfig, resolve_config
from runtime.run_parts import build_method
from runtime.shaping import Shaping
from runtime.video import VideoScorer
from tasks.base import TaskSpec

Log = Callable[[str], Any]


@dataclass
class TaskProbe:
    """One task's probe: the set, the signals scored on it and their rows."""

    probe: ProbeSet
    signals: list[Signal]
    rows: list[SignalRow]
    seconds: float
    frames: int = 0
    clips: int = 0
    amplitude: Amplitude | None = None
    """The reward term the method hands the agent on this set (`harness.probe.amplitude`)."""
    method: Any = None
    """The method the rows were scored with (after the amplitude's fit: its fitted reward)."""


@dataclass
class ProbeResult:
    """Everything ``harness probe`` found."""

    what: str
    """``method (backbone)`` as the summary names it."""
    tasks: list[TaskProbe] = field(default_factory=list)
    seconds: dict[str, float] = field(default_factory=lambda: {"sets": 0.0, "scoring": 0.0})
    """Wall-clock seconds of ``sets`` (play or load) and ``scoring``."""

    @property
    def rows(self) -> list[SignalRow]:
        return [r for t in self.tasks for r in t.rows]

    @property
    def summary(self) -> str:
        return summary_line(self.rows, self.what)


def filming_methods() -> list[str]:
    """The registered methods that film (the ones with a video signal to probe), read from their registrations'
    ``films`` declaration: nothing is imported or built."""
    return [info.name for info in METHODS.infos() if info.films]


def task_stream(seed: int, task_key: str) -> list[int]:
    """The synthetic instrument's seed for one task of a probe: the run seed and a stable hash of the task."""
    return [int(seed), zlib.crc32(task_key.encode())]


def compiled_model(task: TaskSpec) -> Any:
    """A copy of the task's MjModel as compiled, before any reset (episodes bring their scenes)."""
    env = task.make_env(0)
    try:
        return copy.copy(task.handles(env)[0])
    finally:
        env.close()


def _play(args: tuple[str, str, dict[str, Any] | None, ProbeRecipe, str | None, bool]) -> str:
    suite, name, options, recipe, root, refresh = args
    config = task_registry.get_suite(suite).config
    task = task_registry.get_task(suite, name).configured(None if config is None or options is None
                                                          else config(**options))
    probe_set(task, recipe, root=Path(root) if root else None, refresh=refresh, log=lambda _: None)
    return task.key


def prepare_sets(specs: Sequence[TaskSpec], options: Any, recipe: ProbeRecipe | None, root: Path | None,
                 refresh: bool, workers: int, log: Log) -> None:
    """Play every missing probe set first, ``workers`` tasks at a time (each set is one process's work)."""
    from dataclasses import asdict

    todo = [t for t in specs if refresh or not cache_path(t, recipe or default_recipe(t.suite), root).is_file()]
    if not todo or workers <= 1:
        return
    log(f"[probe] playing {len(todo)} probe set(s) in {min(workers, len(todo))} processes (cached afterwards)")
    opts = None if options is None else asdict(options)
    jobs = [(t.suite, t.name, opts, recipe or default_recipe(t.suite), str(root) if root else None, refresh)
            for t in todo]
    import multiprocessing as mp

    with ProcessPoolExecutor(min(workers, len(todo)), mp_context=mp.get_context("spawn")) as pool:
        for key in pool.map(_play, jobs):
            log(f"[probe] {key}: probe set cached")


def probe(*, suite: str = "cw10", tasks: Sequence[str] | None = None, method: str | None = None,
          backbone: str | None = None, views: Sequence[str] | None = None, prompt: str | None = None,
          sets: dict[str, Any] | None = None, checkpoint: Path | None = None, recipe: ProbeRecipe | None = None,
          cache: Path | None = None, refresh: bool = False, workers: int | None = None, fit: bool = True,
          save_reward: Path | None = None, log: Log = print) -> ProbeResult:
    """Probe ``method`` (default: the first registered method that films) on ``tasks`` of ``suite`` (all of them
    by default); see the module docstring. ``fit``: fit the method's reward on each probe set for its amplitude
    (`harness.probe.amplitude`)."""
    if checkpoint is not None:
        return _probe_trained(Path(checkpoint), tasks, views, prompt, recipe, cache, refresh, log)
    method = method or filming_methods()[0]
    overrides: dict[str, Any] = {"method": method, "suite": suite, **(sets or {})}
    if backbone is not None:
        overrides["vlm.backbone"] = backbone
    names = list(tasks or [t.name for t in task_registry.suite_tasks(suite)])
    cfgs = []
    for name in names:
        cfg = resolve_config({**overrides, "task": name})
        task = task_registry.get_task(suite, name).configured(cfg.suite_config)
        cfgs.append((cfg, replace(task, prompt=prompt) if prompt else task))
    t0 = time.perf_counter()
    prepare_sets([t for _, t in cfgs], cfgs[0][0].suite_config, recipe, cache, refresh,
                 workers if workers is not None else min(len(cfgs), os.cpu_count() or 1), log)
    result = ProbeResult("")
    for cfg, task in cfgs:
        filming = cfg.method_info.filming(cfg, task)  # the declaration: nothing is built for a method that films none
        if filming is None:
            raise ConfigError(f"method {cfg.method!r} films nothing, so it has no video signal to probe; methods "
                              f"that film: {', '.join(filming_methods())}")
        m = build_method(cfg, task)
        scorer = VideoScorer.filming(cfg, task, filming, None)
        scorer.backbone.reseed(task_stream(cfg.seed, task.key))  # each task its own draws: ten null rows, replicates
        if scorer.backbone.needs_frames:  # the model is only for rendering; building it costs an env (~0.7 s)
            scorer.model = compiled_model(task)
        try:
            m.setup(scorer.backbone.encode_text)
            result.what = f"{cfg.method} ({scorer.backbone.display_name})"
            result.tasks.append(_probe_task(task, m, scorer, views, recipe, cache, refresh, result, log,
                                            fit=fit))
            if save_reward is not None:
                _save_reward(result.tasks[-1], m, Path(save_reward) / task.suite / task.name, log)
        finally:
            scorer.close()
    log(f"[probe] {len(cfgs)} task(s) in {time.perf_counter() - t0:.1f} s")
    return result


def _views(task: TaskSpec, method: Any, views: Sequence[str] | None) -> list[str]:
    chosen = list(views or method.camera_views())
    rig = task.camera_rig.names()
    bad = [v for v in chosen if v not in rig]
    if bad:
        raise ConfigError(f"--views: unknown view {bad[0]!r} for {task.key}; its rig has: {', '.join(rig)}")
    return chosen


def _save_reward(probed: TaskProbe, method: Any, path: Path, log: Log) -> None:
    """Save the reward fitted on the probe set (the method's state), for a run's ``reward_from``."""
    amp = probed.amplitude
    if amp is None or not amp.fitted:
        raise ConfigError(f"--save-reward: {method.name} fitted no reward on {probed.probe.task}'s probe set "
                          f"({amp.note if amp is not None and amp.note else 'nothing to save'}); it needs the fit "
                          "(not --no-fit)")
    path.parent.mkdir(parents=True, exist_ok=True)
    save_tree(method.state_dict(), path)
    log(f"[probe] {probed.probe.task}: fitted reward saved to {path} (a run starts from it with "
        f"--set reward_from={path})")


def _probe_task(task: TaskSpec, method: Any, scorer: VideoScorer, views: Sequence[str] | None,
                recipe: ProbeRecipe | None, cache: Path | None, refresh: bool, result: ProbeResult, log: Log,
                extra: Callable[[ProbeSet], list[Signal]] | None = None, fit: bool = False) -> TaskProbe:
    chosen = _views(task, method, views)
    t0 = time.perf_counter()
    probe_ = probe_set(task, recipe, root=cache, refresh=refresh, log=log)
    t1 = time.perf_counter()
    frames0, clips0 = scorer.frames_rendered, scorer.clips_encoded
    kept: list[list[Any]] = []
    signals = film(probe_, method, scorer, chosen, log, keep=kept)
    if extra is not None:
        signals += extra(probe_)
    rows = measure_all(probe_, signals)
    t2 = time.perf_counter()
    result.seconds["sets"] += t1 - t0
    result.seconds["scoring"] += t2 - t1
    log(f"[probe] {task.key}: {len(probe_.episodes)} episodes x {len(chosen)} view(s) scored in {t2 - t1:.1f} s")
    if fit:
        log(f"[probe] {task.key}: fitting {method.name}'s reward on the probe set for its amplitude (--no-fit skips)")
    # a method that refits on a schedule declares it (`RewardMethod.cadence`): one update at its next step fits it
    due = method.cadence.next_step if fit and method.cadence is not None else None
    amp = amplitude(probe_, method, kept if fit else None, due)
    result.seconds["amplitude"] = result.seconds.get("amplitude", 0.0) + amp.seconds
    log(amp.line())
    return TaskProbe(probe_, signals, rows, time.perf_counter() - t0, scorer.frames_rendered - frames0,
                     scorer.clips_encoded - clips0, amp, method)


def _probe_trained(path: Path, tasks: Sequence[str] | None, views: Sequence[str] | None, prompt: str | None,
                   recipe: ProbeRecipe | None, cache: Path | None, refresh: bool, log: Log) -> ProbeResult:
    from harness.trained import load_trained

    if prompt is not None:
        raise ConfigError("--prompt with --checkpoint: the trained method was fitted to its run's prompt; probe "
                          "the run as trained, or a fresh method with --prompt")
    trained = load_trained(path, require_backbone=True, log=log)
    try:
        cfg: RunConfig = trained.cfg
        if tasks and list(tasks) != [cfg.task]:
            raise ConfigError(f"--task {','.join(tasks)}: --checkpoint {path} is a run of {trained.task.key}")
        assert trained.scorer is not None
        result = ProbeResult(f"{cfg.method} ({trained.scorer.backbone.display_name}) at step {trained.step:,}")
        shaping = Shaping(trained.method)
        result.tasks.append(_probe_task(trained.task, trained.method, trained.scorer, views, recipe, cache, refresh,
                                        result, log, extra=lambda p: learned(p, trained.method, shaping.r_vlm)))
        return result
    finally:
        trained.close()
