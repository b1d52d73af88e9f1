"""``harness analyze`` and ``harness inspect``: numbers by hand, a tiny synthetic MVR run end to end, bad input.

The hand cases use values whose Pearson correlations are exact (2/sqrt(5), -1); the tiny run's numbers are
recomputed here from the synthetic backbone's formula (score = 0.20 + 0.04 * mean progress of the segment's states +
the view's bias, no noise: its cosine units), the relevance model and eq. (8), independently of the analysis code.
"""

import html.parser
import json
import math
import shutil

import gymnasium as gym
import numpy as np
import pytest
from PIL import Image

from harness.analysis import (
    RunAnalysis,
    Trajectory,
    analyze,
    latex_tables,
    markdown_report,
    read_history,
    trajectory,
)
from harness.cli import main
from harness.inspection import Frame, Strip, inspect_run, rank, write_html, write_png
from harness.trained import load_trained
from methods.base import RewardShape, Segment
from runtime.config import resolve_config
from runtime.envs import TrackedEnv
from runtime.evaluation import Rollout, evaluate
from runtime.recording import record_episode, recording_path
from runtime.runs import RunDir, run_dir
from runtime.segments import segment_states
from runtime.training import train
from tasks import get_task

RUN = {
    "method": "mvr", "vlm.backbone": "synthetic", "synthetic.bias": "az180=0.008", "env.n_envs": 2,
    "agent.learning_starts": 300, "agent.batch_size": 32, "agent.net_arch": "32,32", "agent.gradient_steps": 1,
    "agent.buffer_size": 20000, "eval.episodes": 2, "mvr.render_every": 1, "mvr.pairs_per_epoch": 256,
    "mvr.batch_pairs": 64, "mvr.max_epochs": 3, "mvr.min_segments": 8, "mvr.hidden": 64, "mvr.embed_dim": 32,
    "log.progress": False, "log.tensorboard": False, "suite": "cw10", "task": "window-close", "steps": 2000,
    "mvr.update_every": 1000, "eval.every": 1000, "checkpoint.every": 1000,
}
QUIET = {"log": lambda *_: None}


# ------------------------------------------------------------------------------------------ by hand


def test_one_trajectory_by_hand():
    # 6 steps, segments of 2 from two views: view means 0.4, 0.3, 0.2 against segment task means 1, 2, 3
    ep = Rollout(np.zeros((6, 2), np.float32), np.zeros(2, np.float32), np.array([1, 1, 2, 2, 3, 3], np.float32),
                 np.zeros(6, np.float32), 12.0)
    views = (("a", (0.3, 0.2, 0.1)), ("b", (0.5, 0.4, 0.3)))
    segs = [Segment(np.zeros((2, 2)), v, np.zeros(2), s, 0, start)
            for v, scores in views for start, s in zip((0, 2, 4), scores, strict=True)]
    r_vlm = np.array([-1, -1, -1, -1, -0.5, -0.5])
    t = trajectory(0, ep, segs, r_vlm, np.arange(6.0), {"f": np.full(6, 0.25)}, 2, success_bar=10.0)
    assert t.f_vlm == pytest.approx(0.3)
    assert t.segment_corr == pytest.approx(-1.0) and t.n_segments == 3
    assert t.abs_r_vlm_last == pytest.approx(5 / 6) and t.r_vlm_mean == pytest.approx(-5 / 6)
    assert t.shaped_mean == pytest.approx(2.5) and t.signals == {"f": pytest.approx(0.25)}
    assert t.success == 1.0 and t.task_return == 12.0 and t.task_mean == pytest.approx(2.0)
    # too short for three segments: no per-trajectory correlation; no segment at all: no f^VLM
    assert math.isnan(trajectory(0, ep, segs[:2], r_vlm, r_vlm, {}, 2, None).segment_corr)
    assert math.isnan(trajectory(0, ep, [], r_vlm, r_vlm, {}, 2, None).f_vlm)


def hand_run(label="a", backbone="ViCLIP-L", history=()):
    trajs = [Trajectory(i, 500, ret, ret / 500, succ, fv, 0.0, sh, last, sc, 7, {"f": f})
             for i, (ret, succ, fv, f, sh, last, sc) in enumerate([
                 (4.0, 0.0, 0.1, 0.0, 1.0, 0.9, -1.0), (3.0, 0.0, 0.2, 0.0, 2.0, 0.8, 0.5),
                 (2.0, 1.0, 0.3, 1.0, 3.0, 0.2, math.nan), (1.0, 1.0, 0.4, 1.0, 4.0, 0.4, -0.2)])]
    return RunAnalysis(label, backbone, "mvr", "MVR", 1000, "checkpoint", "flag", {"f": "Learned relevance"}, trajs,
                       list(history), "eval.csv")


def test_run_statistics_by_hand():
    r = hand_run(history=[(1000, 0.0), (2000, 0.5), (3000, 0.25), (4000, 0.1)])
    c = r.correlations()
    # x = 0.1..0.4 against success 0,0,1,1: sum dx*dy = 0.2, sum dx^2 = 0.05, sum dy^2 = 1 -> 0.2 / sqrt(0.05)
    assert c["f_vlm"]["success"] == pytest.approx(2 / math.sqrt(5))
    assert c["f_vlm"]["return"] == pytest.approx(-1.0)
    assert c["signal:f"]["success"] == pytest.approx(1.0)
    assert c["signal:f"]["return"] == pytest.approx(-2 / math.sqrt(5))  # sum dx*dy = -2, sum dx^2 = 1, dy^2 = 5
    assert c["shaped_mean"]["success"] == pytest.approx(2 / math.sqrt(5))
    assert math.isnan(c["r_vlm_mean"]["success"])  # constant
    assert r.negative_fraction() == (pytest.approx(2 / 3), 3)  # -1, 0.5, -0.2 defined; nan left out
    assert r.abs_r_vlm_success() == pytest.approx(0.3)  # the successful two: 0.2, 0.4
    assert r.decay_ratio() == pytest.approx(0.2)  # last 0.1 over the first positive 0.5


def test_tables_in_markdown_and_latex():
    runs = [hand_run("run a"), hand_run("run b"), hand_run("run c", backbone="ViCLIP-B")]
    md = markdown_report(runs)
    assert "| Raw VLM similarity f^VLM | 0.89 | -1.00 |" in md
    assert "| Learned relevance f^MVR | 1.00 | -0.89 |" in md
    assert "| Shaped reward r^MVR | 0.89 | -1.00 |" in md
    assert "| ViCLIP-L (run a) | -1.00 | 67% | -0.89 |" in md  # shared backbones name their run
    assert "| ViCLIP-B | 0.89 | 1.00 | 0.89 |" in md
    tex = latex_tables(runs)
    assert set(tex) == {"reward_correlation.tex", "vlm_reward_quality.tex", "vlm_corr.tex"}
    assert r"\label{tab:vlm_reward_quality_app}" in tex["vlm_reward_quality.tex"]
    assert r"ViCLIP-B & -1.00 & 67\% & -0.89 \\" in tex["vlm_reward_quality.tex"]
    assert r"$\text{corr}(f^{\text{MVR}},\,\text{success})$" in tex["vlm_corr.tex"]
    assert r"Learned relevance $f^{\text{MVR}}$ & 1.00 & -0.89 \\" in tex["reward_correlation.tex"]
    assert tex["reward_correlation.tex"].count(r"\begin{tabular}") == 3


def test_history_prefers_the_eval_column_then_the_proxy(tmp_path):
    run = RunDir(tmp_path)
    run.write_eval([{"step": 1000, "return_mean": 1, "return_std": 0, "success_rate": 0, "episodes": 2}])
    assert read_history(tmp_path)[0] == []
    run.append_updates({"step": 1000, "fresh_abs_r_vlm": 0.4})
    rows, source = read_history(tmp_path)
    assert rows == [(1000, 0.4)] and "proxy" in source
    run.append_eval({"step": 2000, "return_mean": 1, "return_std": 0, "success_rate": 1, "episodes": 2,
                     "r_vlm_abs_last100_success": 0.3})
    rows, source = read_history(tmp_path)
    assert rows == [(2000, 0.3)] and source.startswith("eval.csv")


class Steps(gym.Env):
    """Observation t at step t; episodes alternate 150 steps (success) and 120 steps (no success)."""

    observation_space = gym.spaces.Box(-np.inf, np.inf, (1,), np.float32)
    action_space = gym.spaces.Box(-1, 1, (1,), np.float32)

    def __init__(self):
        self.episodes = -1

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t, self.episodes = 0, self.episodes + 1
        return np.zeros(1, np.float32), {}

    def step(self, action):
        self.t += 1
        length = 150 if self.episodes % 2 == 0 else 120
        done = self.t >= length
        return np.array([self.t], np.float32), 1.0, False, done, {"success": float(done and length == 150)}


class Zero:
    def predict(self, obs, deterministic=True):
        return np.zeros((1, 1), np.float32), None


class Linear:
    shape = RewardShape(per_step=True)

    def reward(self, states):
        return (-states[:, 0] / 100).astype(np.float32)


def test_evaluation_records_abs_r_vlm_of_successful_episodes_last_100_steps():
    env = TrackedEnv(Steps())
    initial = env.snapshot()
    row = evaluate(Zero(), env, 4, initial, method=Linear())
    # successful episodes see states 0..149: the last 100 are 50..149, mean 99.5, |r| = 0.995
    assert row["r_vlm_abs_last100_success"] == pytest.approx(0.995)
    assert row["success_rate"] == 0.5
    # by the success bar instead of the flag (return tasks): 120-step episodes reach a bar of 100 too
    row = evaluate(Zero(), env, 4, initial, method=Linear(), success_bar=100.0)
    assert row["r_vlm_abs_last100_success"] == pytest.approx((0.995 + 0.695) / 2)  # states 20..119: mean 69.5


def test_rank_picks_extremes_apart_and_breaks_ties_by_position():
    values = np.array([5.0, 4.9, 1.0, np.nan, 5.0, 0.0, 3.0, 0.0])
    episodes = np.array([0, 0, 0, 0, 1, 1, 1, 1])
    steps = np.array([0, 1, 2, 3, 0, 1, 2, 3])
    assert rank(values, episodes, steps, 3) == [0, 4, 1]  # the tie 5.0 goes to the earlier episode first
    assert rank(values, episodes, steps, 3, min_gap=2) == [0, 4, 6]  # 4.9 sits 1 step from the 5.0 of episode 0
    assert rank(values, episodes, steps, 2, top=False) == [5, 7]
    assert rank(values, episodes, steps, 10) == [0, 4, 1, 6, 2, 5, 7]  # NaN never chosen


class ImageCounter(html.parser.HTMLParser):
    def __init__(self):
        super().__init__()
        self.images = []

    def handle_starttag(self, tag, attrs):
        if tag == "img":
            self.images.append(dict(attrs)["src"])


def count_images(path):
    parser = ImageCounter()
    parser.feed(path.read_text())
    parser.close()
    assert all(src.startswith("data:image/png;base64,") for src in parser.images)
    return len(parser.images)


def test_png_and_html_pages_hold_every_frame(tmp_path):
    rng = np.random.default_rng(0)
    rows = [[Frame(rng.integers(0, 255, (12, 16, 3), np.uint8), 0.5, -0.25, 1, i) for i in range(k)]
            for k in (3, 3, 2, 3)]
    strips = [Strip(rng.integers(0, 255, (8, 64, 3), np.uint8), 0.7, 4, 64, "observations")]
    png = write_png(rows, ["a", "b", "c", "d"], strips, "r^MVR", tmp_path / "x.png", "title")
    with Image.open(png) as im:
        im.load()
        assert im.size[0] > 100 and im.size[1] > 100
    page = write_html(rows, ["a", "b", "c", "d"], strips, "r^MVR", tmp_path / "x.html", "title", ["a note"])
    assert count_images(page) == 11 + 1
    assert "r_task 0.5 | r^MVR -0.25" in page.read_text()


# ------------------------------------------------------------------------------------------ a tiny run


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("analysis-run")
    result = train(resolve_config({**RUN, "out": str(out)}), **QUIET)
    return result.path


@pytest.mark.slow
def test_analyze_a_synthetic_run_matches_the_formulas(tiny_run, tmp_path):
    n = 4
    runs, paths = analyze([tiny_run], episodes=n, out=tmp_path, **QUIET)
    (res,) = runs
    assert {p.name for p in paths} >= {"reward_quality.md", "reward_correlation.tex", "vlm_reward_quality.tex",
                                       "vlm_corr.tex", "trajectories.csv", "analysis.json", "decay.csv"}
    trained = load_trained(tiny_run, **QUIET)
    try:
        eps = list(trained.rollouts(n))
        method, task = trained.method, trained.task
        assert method.updates >= 1  # f is fitted: the signals are not constant zeros
        # the run's evaluation protocol: its first eval.episodes episodes are the final evaluation's
        final = RunDir(tiny_run).read_eval()[-1]
        assert np.mean([e.task_return for e in eps[:2]]) == pytest.approx(final["return_mean"], rel=1e-5)
        views = method.camera_views()
        assert views == ["az000", "az090", "az180", "az270"]
        bias = np.mean([0.008 if v == "az180" else 0.0 for v in views])
        f_vlm, f_mvr, r_mvr, ret = [], [], [], []
        for ep, t in zip(eps, res.trajectories, strict=True):
            segs = segment_states(ep.observations, 64, 64)
            p = task.progress(segs.astype(np.float64)).mean(1)  # the synthetic score of each segment, before bias
            f_vlm.append(0.20 + 0.04 * p.mean() + bias)  # the instrument's cosine units
            f_mvr.append(np.mean(method.relevance(ep.observations)))
            r_mvr.append(np.mean(ep.task_rewards + method.shape.weight * method.reward(ep.observations)))
            ret.append(ep.task_return)
            assert t.f_vlm == pytest.approx(f_vlm[-1], rel=1e-5)
            assert t.signals["f"] == pytest.approx(f_mvr[-1], rel=1e-5)
            assert t.shaped_mean == pytest.approx(r_mvr[-1], rel=1e-5)
            assert t.n_segments == len(p) == 7
            assert t.segment_corr == pytest.approx(
                np.corrcoef(p, [ep.task_rewards[s:s + 64].mean() for s in range(0, 437, 64)])[0, 1], abs=1e-5)
        c = res.correlations()
        for key, x in (("f_vlm", f_vlm), ("signal:f", f_mvr), ("shaped_mean", r_mvr)):
            assert c[key]["return"] == pytest.approx(np.corrcoef(x, ret)[0, 1], abs=1e-4)
            assert math.isnan(c[key]["success"])  # no episode of a 2000-step run succeeds: undefined
        refs = method.reference_sequences()
        assert len(refs) == len(method.reference) and refs[0].score == pytest.approx(method.reference.scores[0])
    finally:
        trained.close()
    data = json.loads((tmp_path / "analysis.json").read_text())
    assert data[0]["episodes"] == n and data[0]["correlations"]["f_vlm"]["success"] is None
    assert "n/a" in (tmp_path / "reward_quality.md").read_text()


def test_inspect_renders_rollouts_and_reference_strips(tiny_run, tmp_path):
    k = 3
    paths = inspect_run(tiny_run, k=k, episodes=2, out=tmp_path, **QUIET)
    assert [p.name for p in paths] == ["inspect.png", "inspect.html", "frames.json"]
    with Image.open(paths[0]) as im:
        im.load()
    data = json.loads(paths[2].read_text())
    assert "rollouts" in data["source"] and all(len(v) == k for v in data["rows"].values())
    top = data["rows"]["Top-3 by r_task"]
    assert top[0]["r_task"] >= top[-1]["r_task"] >= max(f["r_task"] for f in data["rows"]["Bottom-3 by r_task"])
    n_ref = len(data["reference"])
    assert n_ref >= 1 and all(r["shows"].startswith("observations") for r in data["reference"])
    assert count_images(paths[1]) == 4 * k + n_ref


def test_inspect_reads_recordings_and_shows_a_recorded_reference(tiny_run, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(tiny_run, run)
    trained = load_trained(run, record_physics=True, **QUIET)
    try:
        (ep,) = trained.rollouts(1)
        ref = trained.method.reference_sequences()[0]
    finally:
        trained.close()
    steps = ref.start + np.arange(0, 64, 8)
    frames = np.full((8, 10, 12, 3), 200, np.uint8)
    record_episode(recording_path(run, ref.episode_index), frames={"az090": (steps, frames)}, obs=ep.observations,
                   task_rewards=ep.task_rewards, physics_states=ep.physics)
    paths = inspect_run(run, k=2, episodes=5, out=tmp_path / "out", **QUIET)
    data = json.loads(paths[2].read_text())
    assert data["source"].startswith("1 recorded training episodes")
    assert all(f["episode"] == ref.episode_index for row in data["rows"].values() for f in row)
    assert data["reference"][0]["shows"].startswith("the frames of recording")
    assert count_images(paths[1]) == 4 * 2 + len(data["reference"])


# ------------------------------------------------------------------------------------------ bad input


def run_cli(capsys, *argv):
    rc = main([str(a) for a in argv])
    err = capsys.readouterr().err
    return rc, err


def config_only(tmp_path, method):
    cfg = resolve_config({**RUN, "method": method, "out": str(tmp_path)} if method == "mvr" else
                         {"method": method, "suite": "cw10", "task": "window-close", "out": str(tmp_path)})
    run = RunDir(run_dir(cfg))
    run.create(cfg, get_task("cw10", "window-close"))
    return run.path


def test_bad_input_is_one_line(capsys, tmp_path):
    cases = [
        (["analyze", tmp_path / "nope"], "does not exist"),
        (["analyze", tmp_path], "is not a run directory"),
        (["analyze", config_only(tmp_path / "a", "task-only")], "has no backbone"),
        (["analyze", config_only(tmp_path / "b", "mvr")], "has no checkpoint yet"),
        (["inspect", config_only(tmp_path / "b", "mvr")], "has no checkpoint yet"),
        (["analyze", tmp_path, tmp_path], "several runs need --out"),
        (["analyze", config_only(tmp_path / "b", "mvr"), "--checkpoint", "missing"], "no such checkpoint folder"),
    ]
    for argv, fragment in cases:
        rc, err = run_cli(capsys, *argv)
        assert rc == 2 and fragment in err and len(err.strip().splitlines()) == 1, (argv, err)


def test_inspect_with_an_unknown_view_names_the_views(capsys, tiny_run, tmp_path):
    rc, err = run_cli(capsys, "inspect", tiny_run, "--view", "az045", "--out", tmp_path)
    assert rc == 2 and "az045" in err and "az090" in err
