"""Every re-rendered frame shows its own episode's scene: what the task's reset wrote into the model.

MetaWorld writes object and goal placements into the MjModel at every reset (``body_pos``, ``site_pos``); the
physics state holds no model fields. Each test here runs two envs through several auto-resets (episodes cut to a
few steps) and compares what is re-rendered from episode records (every scoring schedule, recordings, `harness
inspect`'s frames) with a live render of that env at that step, made on a copy of the live model taken right
after its reset. The negative controls show that drawing in another scene (the bug these tests guard) is seen.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.wrappers import TimeLimit
from stable_baselines3.common.vec_env import DummyVecEnv

import tasks
from core.rendering import SCENE_FIELDS, SceneRenderer, apply_scene, capture_scene, scene_from_json, scene_to_json
from methods.base import Episode
from runtime.config import RunConfig
from runtime.envs import TrackedEnv
from runtime.recording import read_recording, recording_path, rerender
from runtime.segments import segment_frame_indices
from runtime.video import VideoScorer
from vlm.backbones.base import VideoTextBackbone

SIZE = 32  # small frames: the comparison is exact at any size
EPISODE = 6  # steps per episode: resets within few steps
TOL = 2  # max abs uint8 difference allowed (measured: 0)

def _cw10_names() -> list[str]:
    from tasks.metaworld.cw10 import CW10_PROMPTS

    return list(CW10_PROMPTS)


HUMANOID = ["stand", "sit_hard", "balance_hard"]


class LiveFrames(gym.Wrapper):
    """Below `TrackedEnv`: renders the live env at every instant an action is taken from, on a copy of the live
    model made right after each reset (so the scene is whatever the reset wrote), from every rig view.

    ``episodes[e][t][view]`` is that picture. Each instant keeps a copy of the live data and each reset a copy of
    every numeric field of the live model; a picture is drawn from them when first looked at (only the frames a
    test compares cost a render), on the renderer's model copy holding that reset's fields; ``lazy=False`` draws
    every picture at its instant (for frames looked at after the env is closed)."""

    def __init__(self, env: gym.Env, task: Any, size: int = SIZE, views: list[str] | None = None,
                 lazy: bool = True) -> None:
        super().__init__(env)
        self.task, self.size, self.lazy = task, size, lazy
        self.views = views or task.camera_rig.names()
        self.episodes: list[list[_Instant]] = []
        self._fields: list[dict[str, np.ndarray]] = []  # per episode: the live model as its reset left it
        self._applied = 0  # the episode whose fields the renderer's model holds
        self._renderer: SceneRenderer | None = None

    def _draw(self) -> None:
        _, data = self.task.handles(self.env)
        instant = _Instant(self, len(self.episodes) - 1, copy.copy(data))
        self.episodes[-1].append(instant)
        if not self.lazy:
            for view in self.views:
                instant[view]

    def picture(self, instant: _Instant, view: str) -> np.ndarray:
        """``view`` of ``instant``: its data copy's kinematics on the model copy as its episode's reset left it
        (MetaWorld's reset leaves positions from before its last qpos write), drawn on that model copy."""
        assert self._renderer is not None
        if instant.episode != self._applied:  # every numeric field of the live model as this reset left it
            for name, value in self._fields[instant.episode].items():
                target = getattr(self._renderer.model, name)
                if target.shape == value.shape and not np.array_equal(target, value, equal_nan=True):
                    target[...] = value
            self._applied = instant.episode
        if not instant.forwarded:  # once: on the fields of its own episode
            mujoco.mj_forward(self._renderer.model, instant.data)
            instant.forwarded = True
        return self._renderer.render(view, data=instant.data)

    def reset(self, **kwargs: Any) -> Any:
        out = self.env.reset(**kwargs)
        model, _ = self.task.handles(self.env)
        if self._renderer is None:  # a copy of the live model now
            self._renderer = SceneRenderer(model, self.task.camera_rig, self.size, self.size)
        self._fields.append(_model_fields(model))
        self.episodes.append([])
        self._draw()
        return out

    def step(self, action: Any) -> Any:
        out = self.env.step(action)
        if not (out[2] or out[3]):
            self._draw()
        return out

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
        super().close()


class _Instant:
    """One instant of a `LiveFrames` episode (a copy of the live data): ``[view]`` is its live picture from that
    view, drawn when first asked for."""

    def __init__(self, live: LiveFrames, episode: int, data: mujoco.MjData) -> None:
        self.live, self.episode, self.data = live, episode, data
        self.forwarded = False
        self.frames: dict[str, np.ndarray] = {}

    def __getitem__(self, view: str) -> np.ndarray:
        if view not in self.live.views:
            raise KeyError(view)
        if view not in self.frames:
            self.frames[view] = self.live.picture(self, view)
        return self.frames[view]


class FrameCatcher(VideoTextBackbone):
    """Stands in for a VLM backbone (deterministic, frame-reading): keeps every clip it is asked to encode."""

    name = "frame-catcher"
    embed_dim = 4

    def __init__(self, frames_per_clip: int) -> None:
        super().__init__()
        self.frames_per_clip = frames_per_clip
        self.clips: list[np.ndarray] = []

    @property
    def display_name(self) -> str:
        return "frame catcher"

    def encode_video(self, frames: np.ndarray) -> np.ndarray:
        self.clips.append(np.array(frames))
        return np.ones((len(frames), 4), np.float32) / 2.0

    def encode_text(self, texts: Sequence[str]) -> np.ndarray:
        return np.ones((len(texts), 4), np.float32) / 2.0

    def similarity(self, video_emb: np.ndarray, text_emb: np.ndarray) -> np.ndarray:
        return np.zeros(len(video_emb), np.float32)


def _cfg() -> RunConfig:
    cfg = RunConfig()
    return replace(cfg, render=replace(cfg.render, width=SIZE, height=SIZE))


def _two_envs(task: Any) -> tuple[DummyVecEnv, list[LiveFrames]]:
    lives: list[LiveFrames] = []

    def make(rank: int) -> Any:
        def _make() -> TrackedEnv:
            live = LiveFrames(TimeLimit(task.make_env(rank), EPISODE), task)
            lives.append(live)
            return TrackedEnv(live, record_physics=True, handles=task.handles)
        return _make

    return DummyVecEnv([make(0), make(1)]), lives


def _episodes(vec: DummyVecEnv, n_steps: int, seed: int = 0) -> list[Episode]:
    """Random actions for ``n_steps`` vector steps; the finished episodes, in completion order."""
    rng = np.random.default_rng(seed)
    vec.seed(seed)
    vec.reset()
    out: list[Episode] = []
    counts = [0] * vec.num_envs
    for _ in range(n_steps):
        actions = rng.uniform(-1, 1, (vec.num_envs, *vec.action_space.shape)).astype(np.float32)
        _, _, _, infos = vec.step(actions)
        for rank, info in enumerate(infos):
            if (rec := info.get("episode_record")) is not None:
                out.append(Episode(index=counts[rank], env_rank=rank, **rec))
                counts[rank] += 1
    return out


SCHEDULES = {  # (segment length, stride, frames per clip, views): what each method films
    "mvr-4view": (4, 2, 2, ["az000", "az090", "az180", "az270"]),  # overlapping multi-frame clips, one view each
    "single-frame": (1, 2, 1, ["corner2"]),  # VLM-RM / FuRL: one frame every stride steps
    "whole-episode": (0, 0, 3, ["az090"]),  # RoboCLIP: one clip over the whole episode
    "all-views": (4, 4, 2, None),  # the all-view ablation: every view of the rig at once
}


def _check_scored_frames(task: Any, tmp_path: Any) -> None:
    vec, lives = _two_envs(task)
    try:
        model, _ = task.handles(vec.envs[0])  # as the training session takes it: env 0's model, before any reset
        cfg = _cfg()
        episodes = _episodes(vec, 2 * EPISODE)  # each env's second episode starts after its auto-reset
        assert sorted({(e.env_rank, e.index) for e in episodes}) == [(r, i) for r in (0, 1) for i in range(2)]
        for name, (length, stride, fpc, views) in SCHEDULES.items():
            views = views or task.camera_rig.names()
            if name in ("mvr-4view", "whole-episode") and task.suite != "cw10":
                views = task.camera_rig.mvr_views()[: len(views)]
            if name == "single-frame" and "corner2" not in task.camera_rig.names():
                views = [task.camera_rig.names()[-1]]
            record = name == "all-views"  # recordings of every view
            scorer = VideoScorer(cfg, task, "synthetic", model, length=length, stride=stride, align="start",
                                 run_dir=tmp_path / name, record=record)
            catcher = FrameCatcher(fpc)
            scorer.backbone, scorer.text = catcher, None  # type: ignore[assignment]
            try:
                for ep in episodes:
                    catcher.clips.clear()
                    scorer.score_episode(ep, views)
                    seg_len = length or ep.length
                    _, idx = segment_frame_indices(ep.length, seg_len, stride or seg_len, fpc, "start")
                    assert len(catcher.clips) == len(views)
                    live = lives[ep.env_rank].episodes[ep.index]
                    for view, clips in zip(views, catcher.clips, strict=True):
                        want = np.stack([[live[int(t)][view] for t in row] for row in idx])
                        diff = np.abs(clips.astype(int) - want.astype(int)).max()
                        assert diff <= TOL, (f"{task.key} {name}: env {ep.env_rank} episode {ep.index} view {view}: "
                                             f"max pixel difference {diff}")
                    if not record or (ep.env_rank, ep.index) not in ((0, 0), (1, 1)):
                        continue
                    # the recording holds the scene: its frames re-render to the live ones from the file alone (env
                    # 0's first episode), and on another env's model (env 1's second episode, after its auto-reset)
                    rec = read_recording(recording_path(tmp_path / name, ep.index))
                    again = rerender(rec, model=None if ep.env_rank == 0 else model)
                    for view in rec.views:
                        want = np.stack([live[int(t)][view] for t in rec.frame_steps[view]])
                        assert np.abs(again[view].astype(int) - want.astype(int)).max() <= TOL
                        np.testing.assert_array_equal(rec.frames[view], again[view])  # PNG: lossless
            finally:
                scorer.close()
    finally:
        vec.close()


@pytest.mark.slow
@pytest.mark.parametrize("name", _cw10_names())
def test_every_cw10_schedule_scores_the_live_frames(name: str, tmp_path: Any) -> None:
    _check_scored_frames(tasks.get_task("cw10", name), tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("name", HUMANOID)
def test_humanoid_schedules_score_the_live_frames(name: str, tmp_path: Any) -> None:
    _check_scored_frames(tasks.get_task("humanoid", name).configured(), tmp_path)


def test_drawing_in_another_episodes_scene_is_seen() -> None:
    """The negative control: an episode's states drawn in the scene of the model before its reset (what every
    scorer did before episodes carried scenes) differ from the live frames by far more than the tolerance."""
    task = tasks.get_task("cw10", "faucet-close")
    vec, lives = _two_envs(task)
    try:
        model, _ = task.handles(vec.envs[0])
        pristine = copy.copy(model)
        episodes = _episodes(vec, 2 * EPISODE)
        with SceneRenderer(pristine, task.camera_rig, SIZE, SIZE) as r:
            for ep in episodes:
                live = lives[ep.env_rank].episodes[ep.index][0]["az000"]
                stale = r.render_states(ep.physics[:1], "az000", None)[0]  # the compiled scene
                right = r.render_states(ep.physics[:1], "az000", ep.scene)[0]
                assert np.abs(stale.astype(int) - live.astype(int)).max() > 50
                assert np.abs(right.astype(int) - live.astype(int)).max() <= TOL
    finally:
        vec.close()


def test_scene_capture_apply_and_json_round_trip() -> None:
    task = tasks.get_task("cw10", "window-close")
    env = task.make_env(0)
    try:
        model, _ = task.handles(env)
        compiled = capture_scene(model)
        env.reset()
        after = capture_scene(model)
        moved = [f for f in SCENE_FIELDS if not np.array_equal(compiled[f], after[f])]
        assert moved == ["body_pos", "site_pos"]  # MetaWorld's reset places the window and the goal
        back = scene_from_json(scene_to_json(after))
        target = copy.copy(model)
        apply_scene(target, compiled)
        assert np.array_equal(target.body_pos, compiled["body_pos"])
        apply_scene(target, back)
        for f in SCENE_FIELDS:  # exact, dtypes restored by the model's arrays
            assert np.array_equal(getattr(target, f), after[f]), f
        with pytest.raises(ValueError, match="'body_pos' has shape"):
            apply_scene(target, {"body_pos": np.zeros((2, 3))})
        with pytest.raises(ValueError, match="not a scene field"):
            apply_scene(target, {"opt_timestep": np.zeros(1)})
    finally:
        env.close()


def test_renderer_never_writes_the_live_model() -> None:
    task = tasks.get_task("cw10", "shelf-place")
    env = task.make_env(0)
    try:
        model, _ = task.handles(env)
        env.reset()
        before = {f: np.array(getattr(model, f)) for f in SCENE_FIELDS}
        offsamples = int(model.vis.quality.offsamples)
        with SceneRenderer(model, task.camera_rig, SIZE, SIZE, "fast") as r:
            r.set_scene({f: v * 0 for f, v in before.items() if f == "body_pos"})
            r.render("az000")
        assert all(np.array_equal(getattr(model, f), before[f]) for f in SCENE_FIELDS)
        assert int(model.vis.quality.offsamples) == offsamples
    finally:
        env.close()


def _model_fields(model: mujoco.MjModel) -> dict[str, np.ndarray]:
    out = {}
    for name in dir(model):
        if name.startswith("_"):
            continue
        value = getattr(model, name, None)
        if isinstance(value, np.ndarray) and value.dtype.kind in "fiu":
            out[name] = np.array(value)
    return out


@pytest.mark.parametrize("suite,name", [("cw10", n) for n in _cw10_names()] + [("humanoid", n) for n in HUMANOID])
def test_resets_write_no_model_field_outside_the_scene(suite: str, name: str) -> None:
    """`SCENE_FIELDS` is complete for every shipped task: three resets change no other model field."""
    task = tasks.get_task(suite, name).configured()
    env = task.make_env(0)
    try:
        model, _ = task.handles(env)
        compiled = _model_fields(model)
        for _ in range(3):
            env.reset()
            now = _model_fields(model)
            changed = sorted(f for f, v in compiled.items()
                             if v.shape == now[f].shape and not np.array_equal(v, now[f], equal_nan=True))
            assert set(changed) <= set(SCENE_FIELDS), changed
    finally:
        env.close()


INSPECT_RUN = {  # a tiny MVR run on a task whose resets move bodies, with 40-step episodes (`forty_steps`)
    "method": "mvr", "vlm.backbone": "synthetic", "env.n_envs": 2, "agent.learning_starts": 100,
    "agent.batch_size": 32, "agent.net_arch": "32,32", "agent.gradient_steps": 1, "agent.buffer_size": 2000,
    "eval.episodes": 1, "mvr.render_every": 1, "mvr.segment_length": 8, "mvr.segment_stride": 8,
    "mvr.min_segments": 8, "mvr.pairs_per_epoch": 64, "mvr.batch_pairs": 16, "mvr.max_epochs": 1, "mvr.hidden": 16,
    "mvr.embed_dim": 8, "log.progress": False, "log.tensorboard": False, "suite": "cw10", "task": "faucet-close",
    "steps": 320, "mvr.update_every": 160, "eval.every": 160, "checkpoint.every": 160, "render.width": 48,
    "render.height": 48,
}


@pytest.fixture
def forty_steps(monkeypatch: pytest.MonkeyPatch) -> Any:
    """The task registry's tasks with 40-step episodes."""
    real = tasks.get_task

    def short(suite: str, name: str) -> Any:
        task = real(suite, name)
        return replace(task, make_env=lambda seed, render=False: TimeLimit(task.make_env(seed), 40))

    monkeypatch.setattr(tasks, "get_task", short)
    return short


def test_inspect_draws_every_frame_in_its_own_episodes_scene(tmp_path: Any, monkeypatch: pytest.MonkeyPatch,
                                                             forty_steps: Any) -> None:
    """`harness inspect`'s ranked frames (from rollouts of the evaluation protocol) equal live renders of the
    eval env at those episodes and steps; four episodes, so three of them follow a reset."""
    import harness.trained as trained_mod
    import runtime.run_parts as parts_mod
    from harness.inspection import collect, ranked_frames
    from runtime.config import resolve_config
    from runtime.training import train

    result = train(resolve_config({**INSPECT_RUN, "out": str(tmp_path)}), log=lambda *_: None)
    lives: list[LiveFrames] = []
    real_make = parts_mod.make_env_fn

    def with_live(task: Any, seed: int, record: bool, sparse: bool, visual: Any = None) -> Any:
        def _make() -> TrackedEnv:
            live = LiveFrames(task.make_env(seed), task, size=48, views=["az090"], lazy=False)  # read after close
            lives.append(live)
            return TrackedEnv(live, record_physics=record, handles=task.handles)
        return _make if record else real_make(task, seed, record, sparse, visual)

    monkeypatch.setattr(parts_mod, "make_env_fn", with_live)  # the envs a loaded run is built with
    trained = trained_mod.load_trained(result.path, record_physics=True, log=lambda *_: None)
    try:
        states = collect(trained, 4, log=lambda *_: None)
        with SceneRenderer(trained.model, trained.task.camera_rig, 48, 48) as renderer:
            rows = ranked_frames(states, 4, 5, renderer, "az090")
    finally:
        trained.close()
    (live,) = lives
    rollouts = live.episodes[-4:]  # the protocol's episodes (earlier resets: the restore of its initial snapshot)
    shown = [f for row in rows for f in row]
    assert len(shown) == 16 and len({f.episode for f in shown}) >= 3
    for f in shown:
        want = rollouts[f.episode][f.step]["az090"]
        assert np.abs(f.image.astype(int) - want.astype(int)).max() <= TOL, (f.episode, f.step)
    stale = [np.abs(f.image.astype(int) - rollouts[0][f.step]["az090"].astype(int)).max() for f in shown
             if f.episode > 0]
    assert max(stale) > 50  # another episode's scene is visibly another picture: the check can fail


@pytest.mark.slow
def test_analyze_a_pixel_observation_run(tmp_path: Any, forty_steps: Any) -> None:
    """A run with ``obs.visual`` rolls out with its visual layer (the policy acts on state + embedding)."""
    from harness.analysis import analyze
    from runtime.config import resolve_config
    from runtime.training import train

    result = train(resolve_config({**INSPECT_RUN, "obs.visual": "test", "obs.width": 32, "obs.height": 32,
                                   "out": str(tmp_path / "run")}), log=lambda *_: None)
    runs, paths = analyze([result.path], episodes=2, out=tmp_path / "analysis", log=lambda *_: None)
    (res,) = runs
    assert len(res.trajectories) == 2 and all(t.n_segments == 5 for t in res.trajectories)
    assert {p.name for p in paths} >= {"reward_quality.md", "trajectories.csv"}
