"""The humanoid camera rig: tracking views around the COM, HumanoidBench's cam_default, offscreen frames."""

from __future__ import annotations

import gc
import math

import mujoco
import numpy as np
import pytest

import tasks
from core.rendering import SceneRenderer, capture_state
from tasks.humanoid.cameras import CAM_DEFAULT_OFFSET, humanoid_rig
from tasks.humanoid.env import H1Env


def camera_position(renderer: SceneRenderer) -> np.ndarray:
    """World position of the camera of the last rendered frame (mean of the two eyes)."""
    cams = renderer._renderer.scene.camera
    return (np.asarray(cams[0].pos) + np.asarray(cams[1].pos)) / 2


def test_rig_views() -> None:
    rig = tasks.get_task("humanoid", "walk").camera_rig
    assert rig.names() == ["az000", "az090", "az180", "az270", "cam_default"]
    assert rig.mvr_views() == ["az000", "az090", "az180", "az270"]
    for name, az in zip(rig.mvr_views(), (0, 90, 180, 270), strict=True):
        v = rig.get(name)
        assert (v.azimuth, v.elevation, v.distance, v.lookat, v.track_body) == (az, -15.0, 4.0, (0, 0, 0), "pelvis")
    cam = rig.get("cam_default")
    assert cam.azimuth == pytest.approx(-116.565, abs=1e-3) and cam.elevation == -15.0
    assert cam.track_body == "pelvis" and 3.5 < cam.distance < 4.0


def test_cameras_track_the_com_and_az180_faces_the_robot() -> None:
    env = H1Env("walk", seed=0)
    renderer = SceneRenderer(env.model, humanoid_rig(), 224, 224)
    try:
        env.reset(seed=0)
        env.data.qpos[0:2] += (3.0, -1.0)  # move the robot: the cameras must follow
        mujoco.mj_forward(env.model, env.data)
        com = env.data.subtree_com[env.model.body("pelvis").id].copy()
        facing = env.data.xmat[env.model.body("pelvis").id].reshape(3, 3)[:, 0]  # the robot's forward axis
        for name in ("az000", "az090", "az180", "az270"):
            renderer.render(name, data=env.data)
            offset = camera_position(renderer) - com
            assert np.linalg.norm(offset) == pytest.approx(4.0, abs=1e-3), name
            assert math.degrees(math.asin(offset[2] / np.linalg.norm(offset))) == pytest.approx(15.0, abs=1e-3)
            if name == "az180":
                assert offset[:2] @ facing[:2] / np.linalg.norm(offset[:2]) > 0.99  # in front of the robot
        renderer.render("cam_default", data=env.data)
        assert camera_position(renderer) - com == pytest.approx(np.array(CAM_DEFAULT_OFFSET), abs=1e-3)
    finally:
        renderer.close()
        env.close()


def test_env_render_frames() -> None:
    env = tasks.get_task("humanoid", "sit_simple").make_env(0, render=True)
    other = H1Env("stand", seed=0, render_mode="rgb_array")
    try:
        env.reset(seed=0)
        frame = env.render()
        assert frame.shape == (224, 224, 3) and frame.dtype == np.uint8 and frame.std() > 10
        env.step(np.zeros(19))
        moved = env.render()
        assert not np.array_equal(frame, moved)
        # Re-rendering a recorded state through the harness reproduces the env's frame.
        state = capture_state(*tasks.get_task("humanoid", "sit_simple").handles(env))
        replay = SceneRenderer(env.unwrapped.model, humanoid_rig(), 224, 224)
        replay.set_state(state)
        again = replay.render("az180")
        replay.close()
        assert np.array_equal(again, moved)
        assert H1Env("stand", seed=0).render() is None
        # Closing one renderer must not corrupt another live one (mujoco.Renderer.close frees GL objects on the
        # current context).
        before = other.render()
        env.close()
        gc.collect()
        assert np.array_equal(other.render(), before)
    finally:
        env.close()
        other.close()


def test_rendering_does_not_change_the_rollout() -> None:
    plain, drawn = H1Env("balance_hard", seed=5), H1Env("balance_hard", seed=5, render_mode="rgb_array")
    try:
        actions = np.random.default_rng(5).uniform(-1, 1, (15, 19))
        a_obs, b_obs = [plain.reset()[0]], [drawn.reset()[0]]
        for a in actions:
            a_obs.append(plain.step(a)[0])
            drawn.render()
            b_obs.append(drawn.step(a)[0])
        assert np.array_equal(np.array(a_obs), np.array(b_obs))
    finally:
        drawn.close()
