"""Segment boundaries and frame indices exactly as documented; rendering touches only the sampled steps."""

from __future__ import annotations

import numpy as np
import pytest

from core.rendering import CameraRig, CameraSpec, SceneRenderer, azimuth_views, capture_state
from runtime.segments import (
    frame_indices,
    render_segment_frames,
    render_segments,
    segment_frame_indices,
    segment_starts,
    segment_states,
)


def test_segment_starts_keep_only_full_segments() -> None:
    assert segment_starts(500) == [0, 64, 128, 192, 256, 320, 384]  # 448 + 64 > 500: tail dropped
    assert segment_starts(128) == [0, 64]
    assert segment_starts(63) == []
    assert segment_starts(200, length=128, stride=16) == [0, 16, 32, 48, 64]
    assert segment_starts(100, length=10, stride=30) == [0, 30, 60, 90]
    with pytest.raises(ValueError):
        segment_starts(100, stride=0)


def test_frame_indices_of_each_alignment() -> None:
    # start (the default): each bin's first step, MVR's code and InternVideo's frames2tensor demo
    assert frame_indices(0, 64, 8).tolist() == [0, 8, 16, 24, 32, 40, 48, 56]
    assert frame_indices(64, 64, 8, align="start").tolist() == [64, 72, 80, 88, 96, 104, 112, 120]
    assert frame_indices(0, 128, 8, align="start").tolist() == list(range(0, 128, 16))
    assert frame_indices(0, 128, 32, align="start").tolist() == list(range(0, 128, 4))  # RoboCLIP's every 4th
    assert frame_indices(0, 10, 3, align="start").tolist() == [0, 3, 6]  # floor(i * 10 / 3)
    # middle: InternVideo's evaluation, (first + last) // 2 of bins [floor(i L / n), floor((i + 1) L / n) - 1]
    assert frame_indices(0, 64, 8, align="middle").tolist() == [3, 11, 19, 27, 35, 43, 51, 59]
    assert frame_indices(0, 10, 3, align="middle").tolist() == [1, 4, 7]  # bins 0-2, 3-5, 6-9
    # bins of 37 steps: 0, 4, 9, 13, 18, 23, 27, 32, 37 (np.linspace(0, 37, 9).astype(int), InternVideo's)
    assert frame_indices(100, 37, 8, align="middle").tolist() == [101, 106, 110, 115, 120, 124, 129, 134]
    # center: floor((2i + 1) L / 2n)
    assert frame_indices(0, 64, 8, align="center").tolist() == [4, 12, 20, 28, 36, 44, 52, 60]
    assert frame_indices(64, 64, 8, align="center").tolist() == [68, 76, 84, 92, 100, 108, 116, 124]
    assert frame_indices(10, 64, 32, align="center").tolist() == [10 + 1 + 2 * i for i in range(32)]
    assert frame_indices(0, 10, 3, align="center").tolist() == [1, 5, 8]
    for align in ("start", "middle", "center"):
        assert frame_indices(0, 64, 1, align=align).tolist() == {"start": [0], "middle": [31], "center": [32]}[align]
        assert frame_indices(0, 64, 0, align=align).tolist() == []
        idx = frame_indices(5, 50, 7, align=align)  # inside the segment, one frame per bin, increasing
        assert idx.min() >= 5 and idx.max() < 55 and (np.diff(idx) > 0).all()
    with pytest.raises(ValueError):
        frame_indices(0, 4, 5)
    with pytest.raises(ValueError, match="align must be one of start, middle, center, got 'end'"):
        frame_indices(0, 64, 8, align="end")  # type: ignore[arg-type]


def test_frame_alignment_is_a_config_choice_of_each_clip_method(tmp_path) -> None:
    from core.config import ConfigError
    from runtime.config import resolve_config, to_dict
    from runtime.run_parts import build_method
    from tasks import get_task

    spec = get_task("cw10", "push")
    for method in ("mvr", "roboclip"):
        assert build_method(resolve_config({"method": method, "steps": 100}), spec).filming.frame_align == "start"
        cfg = resolve_config({"method": method, "steps": 100, f"{method}.frame_align": "middle"})
        assert build_method(cfg, spec).filming.frame_align == "middle"
        assert to_dict(cfg)[method]["frame_align"] == "middle"  # recorded in config.json
        with pytest.raises(ConfigError, match=f"{method}.frame_align must be one of start, middle, center, got 'end'"):
            resolve_config({"method": method, f"{method}.frame_align": "end"})
    # the run's scorer renders with the method's alignment
    from runtime.runs import RunDir
    from runtime.session import TrainingSession

    cfg = resolve_config({"method": "mvr", "steps": 100, "vlm.backbone": "synthetic", "mvr.frame_align": "center",
                          "env.n_envs": 1})
    run = RunDir(tmp_path / "r")
    run.create(cfg, spec)
    session = TrainingSession(cfg, spec, run)
    assert session.scorer is not None and session.scorer.align == "center"


def test_segment_frame_indices_and_states() -> None:
    starts, idx = segment_frame_indices(200, length=64, stride=32, n_frames=4, align="center")
    assert starts.tolist() == [0, 32, 64, 96, 128]
    assert idx[1].tolist() == [40, 56, 72, 88] and idx.shape == (5, 4)
    assert segment_frame_indices(200, length=64, stride=32, n_frames=4)[1][1].tolist() == [32, 48, 64, 80]
    states = np.arange(200 * 2, dtype=float).reshape(200, 2)
    seg = segment_states(states, 64, 64)
    assert seg.shape == (3, 64, 2) and np.array_equal(seg[2], states[128:192])


XML = """
<mujoco>
  <worldbody>
    <light pos="0 0 3"/>
    <geom type="plane" size="2 2 .1" rgba=".8 .8 .8 1"/>
    <body name="arm" pos="0 0 .3">
      <joint name="hinge" type="hinge" axis="0 0 1" damping="0.01"/>
      <geom type="box" size=".4 .05 .05" pos=".4 0 0" rgba="1 .2 .2 1"/>
    </body>
  </worldbody>
</mujoco>
"""


@pytest.fixture(scope="module")
def scene():  # noqa: ANN201
    mujoco = pytest.importorskip("mujoco")
    model = mujoco.MjModel.from_xml_string(XML)
    data = mujoco.MjData(model)
    data.qvel[0] = 3.0  # a spinning arm: every step looks different
    states = []
    for _ in range(96):
        states.append(capture_state(model, data))
        mujoco.mj_step(model, data)
    rig = CameraRig(views=(*azimuth_views([0, 90], distance=2.0, elevation=-45, lookat=(0, 0, 0.3)),
                           CameraSpec(name="top", azimuth=0, elevation=-90, distance=2.5, lookat=(0, 0, 0))))
    renderer = SceneRenderer(model, rig, width=24, height=24, visual="fast")
    yield renderer, np.stack(states)
    renderer.close()


class CountingRenderer:
    """Wraps a SceneRenderer and records which states were loaded."""

    def __init__(self, inner: SceneRenderer) -> None:
        self.inner, self.loaded = inner, []

    def set_scene(self, scene: object) -> None:
        self.inner.set_scene(scene)  # type: ignore[arg-type]

    def set_state(self, state: np.ndarray) -> None:
        self.loaded.append(state)
        self.inner.set_state(state)

    def render(self, view: str) -> np.ndarray:
        return self.inner.render(view)


def test_render_segments_draws_only_the_sampled_frames(scene) -> None:  # noqa: ANN001
    renderer, states = scene
    counting = CountingRenderer(renderer)
    out = render_segment_frames(counting, states, "az000", scene=None, length=32,  # type: ignore[arg-type]
                                stride=32, n_frames=4, align="center")
    assert out.starts.tolist() == [0, 32, 64]
    assert out.indices.tolist() == [[4, 12, 20, 28], [36, 44, 52, 60], [68, 76, 84, 92]]
    assert out.frames.shape == (3, 4, 24, 24, 3) and out.frames.dtype == np.uint8
    assert len(counting.loaded) == 12  # 96 recorded steps, 12 rendered
    loaded_steps = [int(np.flatnonzero((states == s).all(axis=1))[0]) for s in counting.loaded]
    assert loaded_steps == out.rendered_steps.tolist()
    for seg, step in ((0, 0), (2, 3)):  # each frame is the view of its step's recorded state
        renderer.set_state(states[out.indices[seg, step]])
        np.testing.assert_array_equal(out.frames[seg, step], renderer.render("az000"))
    assert len({out.frames[0, j].tobytes() for j in range(4)}) == 4  # the arm moved between sampled steps


def test_overlapping_segments_and_all_views_render_each_step_once(scene) -> None:  # noqa: ANN001
    renderer, states = scene
    counting = CountingRenderer(renderer)
    views = ["az000", "az090", "top"]
    out = render_segments(counting, states, views, scene=None, length=32, stride=16,  # type: ignore[arg-type]
                          n_frames=4, align="start")
    assert set(out) == set(views)
    idx = out["top"].indices
    assert idx[:2].tolist() == [[0, 8, 16, 24], [16, 24, 32, 40]]
    assert idx.size == 20 and len(counting.loaded) == len(np.unique(idx)) == 12  # shared steps loaded once
    np.testing.assert_array_equal(out["az000"].frames[0, 2], out["az000"].frames[1, 0])  # step 16 in both
    assert not np.array_equal(out["az000"].frames, out["az090"].frames)
