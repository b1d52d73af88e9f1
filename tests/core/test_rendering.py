"""Rendering from recorded physics states equals rendering the live env; GL backend selection."""

import copy

import mujoco
import numpy as np
import pytest

import tasks
from core import gl
from core.rendering import SceneRenderer, capture_state


@pytest.mark.parametrize("key, views", [("cw10/hammer", ["az000", "corner2", "gripperPOV"]),
                                        ("humanoid/walk", ["az180", "cam_default"])])
def test_replayed_states_render_pixel_identical_to_the_live_env(key, views):
    spec = tasks.TASKS.get(key)
    env = spec.make_env(0)
    env.reset()
    model, data = spec.handles(env)
    rng = np.random.default_rng(0)
    states, live = [], []
    live_renderer = SceneRenderer(model, spec.camera_rig)
    for _ in range(12):
        env.step(rng.uniform(-1, 1, spec.action_dim).astype(np.float32))
        states.append(capture_state(model, data))
        # the live instant: positions of the current state (a copy, so the rollout is untouched)
        scratch = copy.copy(data)
        mujoco.mj_forward(model, scratch)
        live.append({v: live_renderer.render(v, scratch) for v in views})
    live_renderer.close()
    replay = SceneRenderer(model, spec.camera_rig)
    for state, frames in zip(states, live, strict=True):
        replay.set_state(state)
        for v in views:
            np.testing.assert_array_equal(replay.render(v), frames[v])
    replay.close()
    # frames move with the robot: the first and last differ
    assert np.abs(live[0][views[0]].astype(int) - live[-1][views[0]].astype(int)).mean() > 0.1


def test_gl_backend_override_and_validation(monkeypatch):
    monkeypatch.setenv("MVR_HARNESS_GL", "osmesa")
    assert gl.detect_backend() == "osmesa"
    monkeypatch.setenv("MVR_HARNESS_GL", "vulkan")
    with pytest.raises(ValueError, match="MVR_HARNESS_GL='vulkan' is not a GL backend; valid: egl, osmesa, glfw"):
        gl.detect_backend()
    monkeypatch.delenv("MVR_HARNESS_GL")
    monkeypatch.setattr(gl, "has_nvidia_gpu", lambda: True)
    assert gl.detect_backend() == "egl"


def test_unknown_view_lists_the_rigs_views():
    spec = tasks.get_task("cw10", "push")
    with pytest.raises(KeyError, match="unknown view 'az045'; this rig has: az000, az090"):
        spec.camera_rig.get("az045")
