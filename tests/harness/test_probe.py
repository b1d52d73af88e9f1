"""``harness probe``: the metrics by hand, probe sets (experts succeed, deterministic, cached, frames as live),
the reference scorers' numbers, the command line and its errors, and a trained run's learned signals."""

from __future__ import annotations

import json
import math
import zlib
from collections.abc import Sequence
from dataclasses import replace

import numpy as np
import pytest

import tasks
from core.registry import Entry
from core.stats import auroc, pearson, ranks, spearman
from harness.cli import main
from harness.probe.metrics import pair_agreement, view_spread
from harness.probe.run import probe
from harness.probe.scoring import ALL_VIEWS, STATES, episode_record, step_series
from harness.probe.sets import (
    ProbeRecipe,
    cache_path,
    default_recipe,
    generate,
    load_set,
    probe_set,
    save_set,
)
from methods.base import Segment
from runtime.config import RunConfig
from runtime.segments import segment_frame_indices
from runtime.video import VideoScorer
from tasks.metaworld.expert import ExpertPolicy, scripted_expert
from tests.runtime.test_scene import SIZE, TOL, FrameCatcher, LiveFrames
from vlm.backbones.base import VideoTextBackbone

SMALL = ProbeRecipe(experts=2, expert_tries=4, stops=(0.5,), stopped_seeds=1, noises=(1.5,), noisy_seeds=2,
                    random=3, max_steps=150)
"""9 episodes of 150 steps on window-close (its expert succeeds by step ~80)."""


def use_small_recipe(monkeypatch: pytest.MonkeyPatch) -> None:
    """cw10's registered probe kit with `SMALL` as its default recipe, for this test only."""
    suite = tasks.get_suite("cw10")
    assert suite.probe is not None
    small = replace(suite, probe=replace(suite.probe, recipe=SMALL))
    monkeypatch.setitem(tasks.SUITES._entries, "cw10", Entry("cw10", small, suite.description))
QUIET = {"log": lambda *_: None}
QUIET_PROBE = {**QUIET, "fit": False}  # the amplitude's fit is tested on its own below


def wc():
    return tasks.get_task("cw10", "window-close")


# ------------------------------------------------------------------------------------------ metrics by hand


def test_ranks_and_spearman_by_hand():
    np.testing.assert_array_equal(ranks(np.array([3.0, 1.0, 3.0, 2.0])), [3.5, 1.0, 3.5, 2.0])
    assert spearman([1, 2, 3, 4], [10, 20, 30, 40]) == pytest.approx(1.0)
    assert spearman([1, 2, 3, 4], [4, 3, 2, 1]) == pytest.approx(-1.0)
    # ranks (1,2,3,4) against (1,3,2,4): 1 - 6*sum(d^2)/(n(n^2-1)) = 1 - 6*2/60 = 0.8
    assert spearman([0.1, 0.2, 0.3, 0.4], [5.0, 7.0, 6.0, 9.0]) == pytest.approx(0.8)
    assert spearman([1, math.nan, 3, 4, 5], [1, 2, 3, 4, 6]) == pytest.approx(1.0)  # the nan pair is dropped
    assert math.isnan(spearman([1, 2], [1, 2])) and math.isnan(spearman([1, 1, 1], [1, 2, 3]))
    assert pearson([1, 2, 3], [2, 4, 7]) == pytest.approx(np.corrcoef([1, 2, 3], [2, 4, 7])[0, 1])


def test_auroc_by_hand():
    # positives {0.35, 0.8} against negatives {0.1, 0.4}: 3 of 4 pairs ordered right
    assert auroc([0.1, 0.4, 0.35, 0.8], [0, 0, 1, 1]) == pytest.approx(0.75)
    assert auroc([0.5, 0.5], [0, 1]) == pytest.approx(0.5)  # a tie counts 1/2
    assert auroc([0.0, 1.0, 2.0], [1, 0, 0]) == pytest.approx(0.0)
    assert math.isnan(auroc([0.1, 0.2], [1, 1])) and math.isnan(auroc([0.1, 0.2], [0, 0]))


def test_pair_agreement_and_view_spread_by_hand():
    # truth 0, 1, 2; score 0, 2, 1: pairs (0,1) and (0,2) agree, (1,2) does not
    assert pair_agreement([0.0, 2.0, 1.0], [0.0, 1.0, 2.0]) == pytest.approx(2 / 3)
    assert pair_agreement([0.0, 0.0], [0.0, 1.0]) == pytest.approx(0.5)  # a tied score counts 1/2
    assert math.isnan(pair_agreement([0.0, 1.0], [0.5, 0.51], min_gap=0.02))  # no pair apart by more than 0.02
    assert view_spread({"a": 0.2, "b": 0.7, "c": math.nan}) == pytest.approx(0.5)
    assert math.isnan(view_spread({"a": 0.2}))


def test_step_series_spreads_each_segment_over_its_steps():
    segs = [Segment(np.zeros((4, 1)), "v", np.zeros(2), 0.0, start=s) for s in (0, 2)]
    x = step_series(segs, np.array([1.0, 3.0]), length=4, steps=8)
    np.testing.assert_allclose(x[:6], [1, 1, 2, 2, 3, 3])  # overlap: the mean of both segments
    assert np.isnan(x[6:]).all()  # no segment covers the tail
    np.testing.assert_allclose(step_series(segs[:1], np.array([5.0]), length=0, steps=3), [5, 5, 5])  # whole episode


# ------------------------------------------------------------------------------------------ probe sets


@pytest.mark.slow
def test_the_expert_succeeds_on_every_cw10_task():
    recipe = ProbeRecipe(experts=1, expert_tries=3, stops=(), noises=(), random=0)
    for task in tasks.suite_tasks("cw10"):
        s = generate(task, recipe)
        experts = [e for e in s.episodes if e.behaviour == "expert"]
        assert len(experts) == 1, (task.key, s.notes)
        (e,) = experts
        assert e.length == task.episode_steps and e.success and e.successes[-1] == 1.0, task.key
        assert e.progress.max() > 0.9, task.key  # the oracle agrees: the goal was reached


def test_the_scripted_expert_holds_after_its_first_success():
    pol = ExpertPolicy("window-close", np.random.default_rng(0))
    obs = np.zeros(39)
    assert pol(obs, False).shape == (4,)
    a = pol(obs, True)
    np.testing.assert_array_equal(a[:3], 0.0)  # no hand motion once succeeded, the gripper as last commanded
    np.testing.assert_array_equal(pol(obs, False)[:3], 0.0)  # and it keeps holding
    with pytest.raises(KeyError, match="no SawyerNoSuchTaskV3Policy"):
        scripted_expert("no-such-task")


@pytest.fixture(scope="module")
def small_set(tmp_path_factory):
    root = tmp_path_factory.mktemp("probe-cache")
    return probe_set(wc(), SMALL, root=root, **QUIET), root


def test_a_probe_set_is_graded_deterministic_and_cached(small_set):
    s, root = small_set
    assert [e.behaviour for e in s.episodes] == ["expert", "expert", "stopped-0.50", "noisy-1.5", "noisy-1.5",
                                                 "random", "random", "random"]
    experts = [e for e in s.episodes if e.behaviour == "expert"]
    stopped = next(e for e in s.episodes if e.kind == "stopped")
    assert all(e.success for e in experts) and not stopped.success and not any(
        e.success for e in s.episodes if e.kind == "random")
    assert stopped.seed == experts[0].seed  # the same start, cut short
    assert experts[0].mean_progress > stopped.mean_progress > max(e.mean_progress for e in s.episodes
                                                                   if e.kind == "random")
    again = generate(wc(), SMALL)
    cached = load_set(cache_path(wc(), SMALL, root))
    for a, b, c in zip(s.episodes, again.episodes, cached.episodes, strict=True):
        for name in ("observations", "task_rewards", "successes", "progress", "physics", "final_observation"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
            np.testing.assert_array_equal(getattr(a, name), getattr(c, name))
        assert a.scene.keys() == c.scene.keys() and all(np.array_equal(a.scene[k], c.scene[k]) for k in a.scene)
        np.testing.assert_allclose(a.progress, wc().progress(a.observations), rtol=1e-6)
    assert cached.recipe == SMALL and cached.env_version == wc().env_version


def test_a_damaged_cache_file_is_played_again(tmp_path):
    recipe = replace(SMALL, experts=1, stops=(), noises=(), random=0, max_steps=20)
    path = cache_path(wc(), recipe, tmp_path)
    path.parent.mkdir(parents=True)
    path.write_bytes(b"not a zip file")
    seen = []
    s = probe_set(wc(), recipe, root=tmp_path, log=seen.append)
    assert len(s.episodes) >= 1 and any("does not load" in m and "regenerating" in m for m in seen)
    assert load_set(path).episodes[0].length == 20
    assert cache_path(wc(), recipe, tmp_path) != cache_path(wc(), replace(recipe, seed=7), tmp_path)


@pytest.mark.parametrize("suite,name", [("cw10", "window-close"), ("humanoid", "stand")])
def test_probe_frames_equal_live_frames(suite, name, tmp_path):
    """A probe episode re-rendered from its cached record is the live env's picture at every filmed step."""
    task = tasks.get_task(suite, name)
    lives: list[LiveFrames] = []

    def wrap(env):
        lives.append(LiveFrames(env, task, lazy=False))  # frames read after the env is closed
        return lives[-1]

    recipe = (ProbeRecipe(experts=1, expert_tries=1, stops=(), noises=(), random=1, max_steps=9) if suite == "cw10"
              else replace(default_recipe("humanoid"), passive=0, holds=1, noises=(), random=1, max_steps=9))
    played = generate(task, recipe, wrap=wrap)
    save_set(played, tmp_path / "set.npz")
    cached = load_set(tmp_path / "set.npz")
    env = task.make_env(0)
    model = task.handles(env)[0]
    cfg = RunConfig()
    cfg = replace(cfg, render=replace(cfg.render, width=SIZE, height=SIZE))
    views = task.camera_rig.mvr_views()[:2]
    scorer = VideoScorer(cfg, task, "synthetic", model, length=4, stride=2, align="start")
    catcher = FrameCatcher(2)
    scorer.backbone, scorer.text = catcher, None  # type: ignore[assignment]
    try:
        assert len(cached.episodes) == len(lives) == 2
        for i, (ep, live) in enumerate(zip(cached.episodes, lives, strict=True)):
            catcher.clips.clear()
            scorer.score_episode(episode_record(ep, i), views)
            _, idx = segment_frame_indices(ep.length, 4, 2, 2, "start")
            for view, clips in zip(views, catcher.clips, strict=True):
                want = np.stack([[live.episodes[0][int(t)][view] for t in row] for row in idx])
                assert np.abs(clips.astype(int) - want.astype(int)).max() <= TOL, (task.key, ep.behaviour, view)
    finally:
        scorer.close()
        env.close()
        for live in lives:
            live.close()


# ------------------------------------------------------------------------------------------ the reference scorers


def _row(result, signal="ψ", view=ALL_VIEWS):
    return next(r for r in result.rows if r.signal == signal and r.view == view)


def test_the_oracle_ranks_like_progress_and_the_null_scorer_does_not(small_set):
    _, root = small_set
    oracle = probe(tasks=["window-close"], backbone="synthetic", recipe=SMALL, cache=root, workers=1,
                   **QUIET_PROBE)
    row = _row(oracle)
    assert row.episodes == 8 and row.successes >= 2
    assert row.auroc >= 0.95 and row.spearman_progress >= 0.9 and row.pairs >= 0.9 and row.step_corr > 0.9
    assert row.view_spread == pytest.approx(0.0)
    nulls = [_row(probe(tasks=["window-close"], backbone="synthetic", recipe=SMALL, cache=root, workers=1,
                        sets={"seed": s, "vlm.synthetic_progress": "null"}, **QUIET_PROBE)) for s in range(20)]
    assert abs(np.mean([r.auroc for r in nulls]) - 0.5) <= 0.1
    assert abs(np.mean([r.spearman_progress for r in nulls])) <= 0.15


def test_a_view_bias_shows_as_the_spread_of_the_views(small_set):
    _, root = small_set
    res = probe(tasks=["window-close"], backbone="synthetic", recipe=SMALL, cache=root, workers=1,
                sets={"vlm.synthetic_bias": "az000=0.012,az090=-0.008"}, **QUIET_PROBE)  # cosine units
    views = {r.view: r.mean_score for r in res.rows if r.view != ALL_VIEWS}
    assert views["az000"] - views["az180"] == pytest.approx(0.012, abs=1e-6)
    assert views["az090"] - views["az180"] == pytest.approx(-0.008, abs=1e-6)
    assert _row(res).view_spread == pytest.approx(0.020, abs=1e-6)


def test_roboclip_scores_each_episode_once_and_vlm_rm_through_its_own_reward(small_set):
    _, root = small_set
    rc = probe(tasks=["window-close"], method="roboclip", backbone="synthetic", recipe=SMALL, cache=root, workers=1,
               **QUIET_PROBE)
    sig = rc.tasks[0].signals[0]
    assert all(np.ptp(s) == 0 and np.isfinite(s).all() for s in sig.step_scores)  # one clip spans each episode
    vr = probe(tasks=["window-close"], method="vlm-rm", backbone="synthetic", recipe=SMALL, cache=root, workers=1,
               **QUIET_PROBE)
    (view,) = {r.view for r in vr.rows}
    sig = vr.tasks[0].signals[0]
    steps = sig.step_scores[0]  # vlm_rm.frame_stride 8: a frame every 8 steps, nothing between
    assert np.isfinite(steps[::8]).all() and np.isnan(steps[np.arange(len(steps)) % 8 > 0]).all()
    assert _row(vr, view=view).spearman_progress > 0.9


# ------------------------------------------------------------------------------------------ the command line


def test_the_cli_prints_the_table_and_writes_the_files(small_set, capsys, tmp_path, monkeypatch):
    _, root = small_set
    use_small_recipe(monkeypatch)
    out = tmp_path / "out"
    assert main(["probe", "--suite", "cw10", "--task", "window-close", "--method", "mvr", "--backbone", "synthetic",
                 "--cache", str(root), "--out", str(out), "--set", "mvr.min_updates=300"]) == 0
    text = capsys.readouterr().out
    assert "| cw10/window-close | ψ | all views | 8 |" in text and "AUROC(success) 1.000" in text
    # the amplitude line: w * r_VLM of the f fitted on the probe set, random -> successful states
    line = next(t for t in text.splitlines() if t.startswith("cw10/window-close: amplitude per step:"))
    assert "(random) ->" in line and "(success)" in line and "fitted on the probe set" in line, line
    amp = json.loads((out / "probe.json").read_text())["amplitude"][0]
    assert amp["form"] == "per step" and amp["fitted"] and amp["weight"] == 0.1 and amp["spread"] > 0.05, amp
    names = {p.name for p in out.iterdir()}
    assert {"probe.md", "probe.tex", "probe.csv", "probe.json", "summary.txt", "probe_sets.md",
            "probe_amplitude.md", "cw10_window-close.png"} <= names
    assert "\\toprule" in (out / "probe.tex").read_text()


@pytest.mark.parametrize("argv,match", [
    (["--task", "window-close", "--views", "az000,nope"], "unknown view 'nope' for cw10/window-close"),
    (["--task", "window-close", "--method", "task-only"], "films nothing.*methods that film: .*mvr"),
    (["--task", "no-such-task"], "no-such-task"),
    (["--checkpoint", "/nonexistent/run", "--prompt", "a robot"], "--prompt with --checkpoint"),
])
def test_bad_input_is_one_line(argv, match, capsys, small_set, monkeypatch):
    _, root = small_set
    use_small_recipe(monkeypatch)
    assert main(["probe", "--backbone", "synthetic", "--cache", str(root), *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    import re

    assert re.search(match, err), err


# ------------------------------------------------------------------------------------------ a trained run


@pytest.mark.slow
def test_a_trained_run_adds_its_learned_signals(small_set, tmp_path):
    from runtime.config import resolve_config
    from runtime.training import train
    from tests.harness.test_analysis import RUN

    _, root = small_set
    run = train(resolve_config({**RUN, "out": str(tmp_path)}), **QUIET).path
    res = probe(checkpoint=run, recipe=SMALL, cache=root, **QUIET_PROBE)
    signals = {(r.signal, r.view) for r in res.rows}
    assert {("f", STATES), ("r_VLM", STATES), ("ψ", ALL_VIEWS)} <= signals
    assert "at step 2,000" in res.what
    with pytest.raises(Exception, match="is a run of cw10/window-close"):
        probe(checkpoint=run, tasks=["hammer"], recipe=SMALL, cache=root, **QUIET_PROBE)


class BrightnessBackbone(VideoTextBackbone):
    """A frame-reading, deterministic stand-in for a video VLM: a clip's score is its mean pixel value (so frames
    must exist)."""

    name = "brightness"
    frames_per_clip = 2
    embed_dim = 2

    def __init__(self, **_: object) -> None:
        super().__init__()

    @property
    def display_name(self) -> str:
        return "brightness (test stand-in)"

    def encode_text(self, texts: Sequence[str]) -> np.ndarray:
        return np.ones((len(texts), 2), np.float32)

    def encode_video(self, frames: np.ndarray) -> np.ndarray:
        m = frames.reshape(len(frames), -1).mean(axis=1) / 255.0
        return np.stack([m, 1 - m], axis=1).astype(np.float32)

    def similarity(self, video_emb: np.ndarray, text_emb: np.ndarray) -> np.ndarray:
        return video_emb[:, 0]


def test_a_frame_reading_backbone_renders_the_probe_episodes(small_set, monkeypatch):
    """With a backbone that reads frames the scorer gets the task's model and renders each clip's frames."""
    import runtime.video

    _, root = small_set
    monkeypatch.setattr(runtime.video, "make_backbone", lambda name, **kw: BrightnessBackbone())
    res = probe(tasks=["window-close"], backbone="viclip-b", recipe=SMALL, cache=root, workers=1,
                sets={"render.width": 32, "render.height": 32}, **QUIET_PROBE)
    t = res.tasks[0]
    assert t.frames == 8 * 4 * 2 * 2  # 8 episodes x 4 views x 2 segments of 64 steps x 2 frames
    assert t.clips == 8 * 4 * 2
    assert all(np.isfinite(s.episode_scores).all() and (s.episode_scores > 0).all() for s in t.signals)


def test_the_amplitude_is_the_term_the_agent_receives(small_set):
    probe_, root = small_set
    kw = {"tasks": ["window-close"], "backbone": "synthetic", "recipe": SMALL, "cache": root, "workers": 1, **QUIET}
    # RoboCLIP: one bonus per episode, weight 1 * the whole episode's score, 0.20 + 0.04 * mean progress (no noise)
    amp = probe(method="roboclip", **kw).tasks[0].amplitude
    assert amp is not None and amp.form == "per episode" and amp.fitted
    bonus = [0.20 + 0.04 * float(np.mean(e.progress, dtype=np.float64)) for e in probe_.episodes]
    succ = np.array([e.success for e in probe_.episodes])
    rand = np.array([e.kind == "random" for e in probe_.episodes])
    assert amp.high == pytest.approx(np.mean(np.array(bonus)[succ]), abs=1e-5)
    assert amp.low == pytest.approx(np.mean(np.array(bonus)[rand]), abs=1e-5)
    # VLM-RM: w * f(s), f fitted to the frames' scores (on this small set of 152 frames the fit itself is poor:
    # tests/methods/test_vlm_rm.py checks the standardised fit); at MVR's earlier w = 0.1 almost nothing
    fitted = probe(method="vlm-rm", **kw).tasks[0].amplitude
    assert fitted is not None and fitted.form == "per step" and fitted.weight == 1.0 and fitted.fitted
    assert math.isfinite(fitted.spread) and fitted.spread_std > 0
    raw = probe(method="vlm-rm", sets={"vlm_rm.standardize_targets": False, "vlm_rm.weight": 0.1},
                **kw).tasks[0].amplitude
    assert raw is not None and abs(raw.spread) < 0.005, raw
    # FuRL learns its reward with the agent: named, not measured
    furl = probe(method="furl", **kw).tasks[0].amplitude
    assert furl is not None and furl.form == "per sampled batch" and not math.isfinite(furl.spread)
    assert "learned with the agent" in furl.line()


def test_each_task_of_a_probe_draws_its_own_null_scores(monkeypatch):
    """The null reference rows are replicates: the instrument's generator is seeded per task, not by the run seed
    alone (which gave every task the same draws)."""
    import harness.probe.run as probe_run

    draws: dict[str, list[float]] = {}

    def fake_probe_task(task, m, scorer, *args, **kw):
        draws.setdefault(task.key, []).extend(scorer.backbone.mean_progress(np.zeros((3, 2, task.obs_dim))))
        return "row"

    monkeypatch.setattr(probe_run, "prepare_sets", lambda *a, **k: None)
    monkeypatch.setattr(probe_run, "_probe_task", fake_probe_task)
    for _ in range(2):  # twice: the same draws again
        probe_run.probe(tasks=["window-close", "push"], backbone="synthetic", workers=1, log=lambda _: None,
                        sets={"seed": 5, "vlm.synthetic_progress": "null"})
    wc, push = draws["cw10/window-close"], draws["cw10/push"]
    assert wc[:3] == wc[3:] and push[:3] == push[3:]  # reproducible
    assert wc[:3] != push[:3]  # and not one replicate shared by the tasks
    assert probe_run.task_stream(5, "cw10/push") == [5, zlib.crc32(b"cw10/push")]
