"""CW10 tasks: prompts, spaces, episode length, seeding, and the camera rig's images."""

import mujoco
import numpy as np
import pytest

import tasks
from core.rendering import SceneRenderer
from tasks.metaworld.cw10 import CW10_PROMPTS

CW10 = ["hammer", "push-wall", "faucet-close", "push-back", "stick-pull", "handle-press-side", "push",
        "shelf-place", "window-close", "peg-unplug-side"]


def test_suite_lists_the_ten_tasks_in_cw10_order():
    assert [t.name for t in tasks.suite_tasks("cw10")] == CW10


@pytest.mark.parametrize("name", CW10)
def test_task_builds_with_paper_prompt_spaces_and_500_step_episodes(name):
    spec = tasks.get_task("cw10", name)
    assert spec.prompt == CW10_PROMPTS[name] and spec.metric == "success" and spec.paper_budget == 1_000_000
    env = spec.make_env(0)
    obs, _ = env.reset()
    assert obs.shape == (39,) and env.observation_space.shape == (39,)
    assert env.action_space.shape == (4,)
    assert np.all(env.action_space.low == -1) and np.all(env.action_space.high == 1)
    steps, truncated, terminated = 0, False, False
    while not (terminated or truncated):
        _, _, terminated, truncated, info = env.step(np.zeros(4, np.float32))
        steps += 1
    assert steps == 500 and truncated and not terminated and "success" in info
    env.close()


def _rollout(seed, n=20):
    env = tasks.get_task("cw10", "push").make_env(seed)
    obs = [env.reset()[0]]
    rng = np.random.default_rng(0)
    for _ in range(n):
        obs.append(env.step(rng.uniform(-1, 1, 4).astype(np.float32))[0])
    obs.append(env.reset()[0])  # the second episode's goal comes from the seeded sampler too
    return np.stack(obs)


def test_same_seed_same_observations_different_seed_different():
    a, b, c = _rollout(0), _rollout(0), _rollout(1)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a[0], c[0])
    assert not np.allclose(a[-1], c[-1])


def test_success_is_not_an_early_termination():
    env = tasks.get_task("cw10", "window-close").make_env(0)
    layers, w = [], env
    while hasattr(w, "env"):
        layers.append(w)
        w = w.env
    flags = [layer.terminate_on_success for layer in layers if hasattr(layer, "terminate_on_success")]
    assert flags == [False]


@pytest.fixture(scope="module")
def rig_images():
    spec = tasks.get_task("cw10", "window-close")
    env = spec.make_env(0)
    env.reset()
    model, data = spec.handles(env)
    renderer = SceneRenderer(model, spec.camera_rig)
    images = {v: renderer.render(v, data) for v in spec.camera_rig.names()}
    yield spec, model, data, renderer, images
    renderer.close()


def test_every_rig_camera_renders_224_rgb(rig_images):
    spec, *_, images = rig_images
    assert set(images) >= {"az000", "az090", "az180", "az270", "corner", "corner2", "corner3", "corner4",
                           "gripperPOV"}
    for name, img in images.items():
        assert img.shape == (224, 224, 3) and img.dtype == np.uint8, name
        assert img.std() > 5, f"{name} is blank"


def test_the_four_azimuth_views_differ(rig_images):
    *_, images = rig_images
    views = ["az000", "az090", "az180", "az270"]
    for i, a in enumerate(views):
        for b in views[i + 1:]:
            diff = np.abs(images[a].astype(int) - images[b].astype(int)).mean()
            assert diff > 10, f"{a} and {b} look alike (mean abs diff {diff:.1f})"


def test_named_cameras_come_out_upright(rig_images):
    spec, model, data, renderer, images = rig_images
    for view in spec.camera_rig.views:
        if view.kind != "fixed" or view.name in ("topview", "gripperPOV", "behindGripper"):
            continue
        cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, view.camera)
        image_up = data.cam_xmat[cam].reshape(3, 3)[:, 1]  # camera y axis = image "up" in world coordinates
        upside_down = image_up[2] < 0
        assert view.rotate_180 == upside_down, f"{view.name}: world-up image axis {image_up}"
        # the rotation is a 180-degree turn of the raw image, not a flip
        renderer._renderer.update_scene(data, camera=cam)
        renderer._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        renderer._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        raw = renderer._renderer.render()
        np.testing.assert_array_equal(images[view.name], np.rot90(raw, 2))
