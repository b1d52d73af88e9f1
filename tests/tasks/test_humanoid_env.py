"""The humanoid suite's H1 model, scenes and gymnasium envs against the spec's numbers."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import gymnasium
import mujoco
import numpy as np
import pytest

import tasks
from core.registry import UnknownNameError
from tasks.humanoid import catalog, robot, scenes
from tasks.humanoid.env import H1Env
from tasks.humanoid.rewards import TASK_RULES

ROOT = Path(__file__).resolve().parents[2]
OBS_DIM = {"sit_hard": 64, "balance_simple": 64, "balance_hard": 77}


@pytest.fixture(scope="module")
def envs() -> dict[str, H1Env]:
    """One env per task, shared by the tests of this module (each compile takes ~0.7 s)."""
    return {t: H1Env(t, seed=0) for t in catalog.TASK_NAMES}


def keyframe_state(env: H1Env) -> None:
    """Put the env exactly at its keyframe (no noise), positions computed."""
    mujoco.mj_resetData(env.model, env.data)
    env.data.qpos[:] = scenes.keyframe_qpos(env.task)
    mujoco.mj_forward(env.model, env.data)


# --- registration --------------------------------------------------------------------------------------

def test_suite_registration_order_and_fields() -> None:
    specs = tasks.suite_tasks("humanoid")
    assert [s.name for s in specs] == ["stand", "walk", "run", "stair", "slide", "sit_simple", "sit_hard",
                                       "balance_simple", "balance_hard", "pole"]
    bars = {"stand": 800, "walk": 700, "run": 700, "stair": 700, "slide": 700, "sit_simple": 750, "sit_hard": 750,
            "balance_simple": 800, "balance_hard": 800, "pole": 700}
    prompts = {"stand": "a humanoid robot standing", "walk": "a humanoid robot walking",
               "run": "a humanoid robot running", "stair": "a humanoid robot walking",
               "slide": "a humanoid robot walking", "sit_simple": "a humanoid robot sitting on a chair",
               "sit_hard": "a humanoid robot sitting on a chair",
               "balance_simple": "a humanoid robot balancing on the board",
               "balance_hard": "a humanoid robot balancing on the board",
               "pole": "a humanoid robot walking forward through a forest of poles"}
    for s in specs:
        assert (s.metric, s.episode_steps, s.paper_budget, s.action_dim, s.max_return) == (
            "return", 1000, 10_000_000, 19, 1000.0)
        assert s.success_bar == bars[s.name] and s.prompt == prompts[s.name]
        assert s.obs_dim == OBS_DIM.get(s.name, 51)
        assert s.description and s.env_version.startswith("mvr humanoid h1 humanoidbench-h1_pos v1, mujoco ")
        assert s.camera_rig.default_views == ("az000", "az090", "az180", "az270")
        assert s.progress is not None
        assert s.extra["gym_id"] in gymnasium.registry


def test_import_builds_no_model_and_reimport_is_safe() -> None:
    code = ("import importlib, tasks, tasks.humanoid as h\n"
            "from tasks.humanoid import scenes\n"
            "assert scenes._compiled.cache_info().currsize == 0\n"
            "import gymnasium; gymnasium.register  # noqa\n"
            "h.TASK_NAMES\n")
    subprocess.run([sys.executable, "-c", code], cwd=ROOT, check=True, timeout=60)


def test_unknown_names_are_explained() -> None:
    with pytest.raises(UnknownNameError, match="valid humanoid tasks: stand, walk"):
        H1Env("wlak")
    with pytest.raises(UnknownNameError, match="Did you mean 'sit_hard'"):
        tasks.get_task("humanoid", "sit-hard")
    with pytest.raises(ValueError, match="render_mode"):
        H1Env("stand", render_mode="human")
    with pytest.raises(ValueError, match="valid: az000, az090, az180, az270, cam_default"):
        H1Env("stand", render_view="front")


def test_gymnasium_make() -> None:
    env = gymnasium.make("mvr/h1-walk-v0")
    obs, _ = env.reset(seed=3)
    assert obs.shape == (51,) and env.spec is not None and env.spec.max_episode_steps == 1000
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert 0.0 <= reward <= 1.0 and {"small_control", "standing", "upright", "move"} <= set(info)
    env.close()


# --- robot model ---------------------------------------------------------------------------------------

def test_robot_model(envs: dict[str, H1Env]) -> None:
    m = envs["stand"].model
    pelvis = m.body("pelvis").id
    assert m.body_subtreemass[pelvis] == pytest.approx(51.65, abs=0.5)
    assert m.body_subtreemass[pelvis] == pytest.approx(51.650, abs=0.01)
    assert m.body("left_ankle_link").mass[0] == pytest.approx(0.552448)
    assert m.body("right_ankle_link").mass[0] == pytest.approx(0.552448)
    for side in ("left", "right"):
        assert tuple(m.joint(f"{side}_hip_pitch").range) == pytest.approx((-3.14, 2.53))
    hinges = [m.joint(j) for j in robot.JOINTS]
    assert all(j.damping[0] == 1.0 and j.armature[0] == pytest.approx(0.1) for j in hinges)
    assert [m.actuator(i).name for i in range(m.nu)] == list(robot.JOINTS)
    for i, name in enumerate(robot.JOINTS):
        kp, kv, force = robot.SERVO_CLASSES[robot.joint_class(name)]
        assert m.actuator_trnid[i, 0] == m.joint(name).id
        assert m.actuator_gainprm[i, 0] == kp
        assert tuple(m.actuator_biasprm[i, :3]) == (0.0, -kp, -kv)
        assert tuple(m.actuator_forcerange[i]) == (-force, force) and m.actuator_forcelimited[i]
        assert tuple(m.actuator_ctrlrange[i]) == tuple(m.jnt_range[m.joint(name).id]) and m.actuator_ctrllimited[i]
    assert robot.SERVO_CLASSES["torso"] == (300.0, 6.0, 200.0)
    assert robot.joint_class("right_shoulder_yaw") == "shoulder2"
    for name, body, pos in robot.SITES:
        assert m.site_bodyid[m.site(name).id] == m.body(body).id
        assert tuple(m.site_pos[m.site(name).id]) == pytest.approx(pos)
    sensor = m.sensor(robot.COM_VELOCITY_SENSOR)
    assert sensor.type[0] == mujoco.mjtSensor.mjSENS_SUBTREELINVEL and sensor.objid[0] == pelvis


def test_servo_force_law(envs: dict[str, H1Env]) -> None:
    env = envs["stand"]
    keyframe_state(env)
    m, d = env.model, env.data
    rng = np.random.default_rng(0)
    d.qvel[6:] = rng.normal(0, 2, 19)
    d.ctrl[:] = rng.uniform(m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1])
    mujoco.mj_forward(m, d)
    q, qd = d.qpos[7:], d.qvel[6:]
    kp, kv = m.actuator_gainprm[:, 0], -m.actuator_biasprm[:, 2]
    expected = np.clip(kp * (d.ctrl - q) - kv * qd, m.actuator_forcerange[:, 0], m.actuator_forcerange[:, 1])
    assert np.allclose(d.actuator_force, expected)


def test_keyframe_heights(envs: dict[str, H1Env]) -> None:
    for task, env in envs.items():
        keyframe_state(env)
        q = env.quantities()
        lift = 0.4 if task.startswith("balance") else 0.0  # the board top is 0.4 m up
        assert q.pelvis_pos[2] == pytest.approx(0.98 + lift), task
        assert q.head_height == pytest.approx(1.68 + lift, abs=0.01), task
        assert q.left_foot_height == pytest.approx(0.019 + lift, abs=0.002), task
        assert q.right_foot_height == pytest.approx(0.019 + lift, abs=0.002), task
        assert env.data.subtree_com[env.model.body("pelvis").id, 2] == pytest.approx(0.9466 + lift, abs=0.001)
        assert q.torso_upright == pytest.approx(1.0)
    assert tuple(envs["balance_simple"].data.qpos[:3]) == pytest.approx((-0.1, 0.0, 1.38))


def test_physics_options(envs: dict[str, H1Env]) -> None:
    for env in envs.values():
        opt = env.model.opt
        assert opt.timestep == 0.002 and opt.iterations == 100 and opt.ls_iterations == 50
        assert opt.solver == mujoco.mjtSolver.mjSOL_NEWTON and opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
        assert opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL
        assert not opt.disableflags & mujoco.mjtDisableBit.mjDSBL_EULERDAMP
        assert env.model.geom(0).name == "floor"


# --- scenes ----------------------------------------------------------------------------------------------

def _box_tops(m: mujoco.MjModel, prefix: str) -> list[tuple[float, float]]:
    """(top z, x half-length) of the boxes whose names start with prefix, bottom to top."""
    ids = [i for i in range(m.ngeom) if m.geom(i).name.startswith(prefix)]
    return sorted((float(m.geom_pos[i, 2] + m.geom_size[i, 2]), float(m.geom_size[i, 0])) for i in ids)


def test_stairs(envs: dict[str, H1Env]) -> None:
    m = envs["stair"].model
    steps = _box_tops(m, "stair0_")
    assert len(steps) == 5
    risers = np.diff([0.0] + [z for z, _ in steps])
    treads = -np.diff([h for _, h in steps])
    assert risers == pytest.approx([0.18] * 5) and treads == pytest.approx([0.6] * 4)
    assert steps[0][1] * 2 == pytest.approx(5.4)  # footprint
    xs = sorted({round(float(m.geom_pos[i, 0]), 6) for i in range(m.ngeom) if m.geom(i).name.startswith("stair")
                 and "wall" not in m.geom(i).name})
    assert xs == [3.2, 9.2, 15.2, 21.2]
    for name in ("stair_wall_left", "stair_wall_right", "stair_wall_back"):
        g = m.geom(name)
        assert g.rgba[3] == 0.0 and g.group[0] == 3 and g.contype[0] and g.conaffinity[0]


def test_slides(envs: dict[str, H1Env]) -> None:
    env = envs["slide"]
    keyframe_state(env)
    m, d = env.model, env.data
    gid = m.geom("slide0").id
    mesh = m.geom_dataid[gid]
    verts = m.mesh_vert[m.mesh_vertadr[mesh]:m.mesh_vertadr[mesh] + m.mesh_vertnum[mesh]]
    world = d.geom_xpos[gid] + verts @ d.geom_xmat[gid].reshape(3, 3).T
    xs, zs = world[:, 0], world[:, 2]
    assert zs.max() == pytest.approx(1.75) and zs.min() == pytest.approx(0.0, abs=1e-6)
    ridge_x = xs[np.argmax(zs)]
    assert ridge_x == pytest.approx(5.3) and xs.min() == pytest.approx(0.3) and xs.max() == pytest.approx(10.3)
    assert math.degrees(math.atan2(zs.max(), ridge_x - xs.min())) == pytest.approx(19.29, abs=0.01)
    assert np.ptp(world[:, 1]) == pytest.approx(10.0)
    slides = sorted(float(d.geom_xpos[i, 0] - d.geom_xpos[gid, 0]) for i in range(m.ngeom)
                    if m.geom(i).name.startswith("slide") and "wall" not in m.geom(i).name)
    assert slides == pytest.approx([10.0 * k for k in range(9)])
    assert m.geom("slide_wall_back").rgba[3] == 0.0


def test_chair(envs: dict[str, H1Env]) -> None:
    for task, free in (("sit_simple", False), ("sit_hard", True)):
        m = envs[task].model
        chair = m.body("chair").id
        assert m.body_mass[chair] == pytest.approx(15.748)
        # spec section 2 rounds HumanoidBench's compiled COM (-0.0591212, 0, 0.4796647), section 3b's values
        assert tuple(m.body_ipos[chair]) == pytest.approx((-0.059, 0.0, 0.48), abs=5e-4)
        assert tuple(m.body_ipos[chair]) == pytest.approx(scenes.HB_PROP_INERTIALS["chair"][1])
        assert np.all(m.body_inertia[chair] > 0)
        assert (m.body_jntnum[chair] == 1) == free
        if free:
            assert m.jnt_type[m.body_jntadr[chair]] == mujoco.mjtJoint.mjJNT_FREE
        else:
            assert m.body_weldid[chair] == 0  # welded to the world
        seat = m.geom("chair_seat").id
        assert m.geom_pos[seat, 2] + m.geom_size[seat, 2] == pytest.approx(0.475)
        assert tuple(m.geom_size[m.geom("chair_back").id]) == pytest.approx((0.02, 0.21, 0.2))
    d = envs["sit_simple"].data
    mujoco.mj_forward(envs["sit_simple"].model, d)
    assert tuple(d.xpos[envs["sit_simple"].model.body("chair").id]) == pytest.approx((-0.25, 0.0, 0.0))


def test_balance_props(envs: dict[str, H1Env]) -> None:
    for task, free in (("balance_simple", False), ("balance_hard", True)):
        m = envs[task].model
        board, pivot = m.body(scenes.BOARD).id, m.body(scenes.PIVOT).id
        # section 3b: HumanoidBench's compiled pivot mass 20.5795 (section 2 rounds it to 20.58)
        assert m.body_mass[board] == pytest.approx(19.8) and m.body_mass[pivot] == pytest.approx(20.5795)
        assert tuple(m.geom_size[m.geom(scenes.BOARD_GEOM).id]) == pytest.approx((0.15, 0.55, 0.03))
        assert m.geom_size[m.geom(scenes.PIVOT_GEOM).id, 0] == pytest.approx(0.17)
        assert m.body_jntnum[board] == 1 and (m.body_jntnum[pivot] == 1) == free


# --- env API ---------------------------------------------------------------------------------------------

def test_spaces_and_obs_layout(envs: dict[str, H1Env]) -> None:
    for task, env in envs.items():
        assert env.action_space.shape == (19,) and env.action_space.dtype == np.float32
        assert (env.action_space.low == -1).all() and (env.action_space.high == 1).all()
        obs, info = env.reset(seed=0)
        assert obs.shape == (OBS_DIM.get(task, 51),) == env.observation_space.shape and obs.dtype == np.float64
        assert np.array_equal(obs, np.concatenate([env.data.qpos, env.data.qvel]))
        assert env.observation_space.contains(obs)


def test_action_mapping(envs: dict[str, H1Env]) -> None:
    env = envs["walk"]
    low, high = env.model.actuator_ctrlrange.T
    for a, expected in ((-1.0, low), (1.0, high), (0.0, (low + high) / 2)):
        env.reset(seed=0)
        env.step(np.full(19, a, dtype=np.float32))
        assert env.data.ctrl == pytest.approx(expected)
    assert env.data.ctrl[2] == pytest.approx((-3.14 + 2.53) / 2)  # hip pitch midpoint, not the standing pose
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(18))
    with pytest.raises(ValueError, match="non-finite"):
        env.step(np.full(19, np.nan))


def test_reset_noise_and_seeding(envs: dict[str, H1Env]) -> None:
    env = envs["stand"]
    obs0, _ = env.reset(seed=7)
    key = scenes.keyframe_qpos("stand")
    noise = obs0[:26] - key
    assert 0 < np.abs(noise).max() <= 0.01 + 1e-9 and np.count_nonzero(noise) > 20
    assert np.linalg.norm(obs0[3:7]) == pytest.approx(1.0) and not obs0[26:].any()
    obs1, _ = env.reset()  # continues the stream
    assert not np.array_equal(obs0, obs1)
    assert np.array_equal(env.reset(seed=7)[0], obs0)
    assert not np.array_equal(env.reset(seed=8)[0], obs0)
    fresh = H1Env("stand", seed=7)  # the constructor seed = reset(seed=7)
    assert np.array_equal(fresh.reset()[0], obs0)


def _rollout(env: H1Env, seed: int, steps: int = 25) -> tuple[np.ndarray, np.ndarray]:
    obs, _ = env.reset(seed=seed)
    actions = np.random.default_rng(seed).uniform(-1, 1, (steps, 19))
    trace, rewards = [obs], []
    for a in actions:
        obs, r, *_ = env.step(a)
        trace.append(obs)
        rewards.append(r)
    return np.array(trace), np.array(rewards)


def test_same_seed_same_rollout(envs: dict[str, H1Env]) -> None:
    a_obs, a_rew = _rollout(envs["balance_hard"], 3)
    b_obs, b_rew = _rollout(H1Env("balance_hard", seed=99), 3)
    assert np.array_equal(a_obs, b_obs) and np.array_equal(a_rew, b_rew)
    c_obs, _ = _rollout(envs["balance_hard"], 4)
    assert not np.array_equal(a_obs[0], c_obs[0])


def test_sit_hard_placement_is_seeded(envs: dict[str, H1Env]) -> None:
    env = envs["sit_hard"]
    poses = []
    for seed in range(6):
        obs, _ = env.reset(seed=seed)
        w, z = obs[3], obs[6]
        yaw = 2 * math.atan2(z, w)
        assert 0.2 <= obs[0] <= 0.4 and -0.15 <= obs[1] <= 0.15 and -1.8 <= yaw <= 1.8
        assert obs[4] == 0.0 and obs[5] == 0.0
        assert tuple(obs[26:29]) == pytest.approx((-0.25, 0.0, 0.0), abs=0.01)  # the chair stays, with noise
        poses.append((obs[0], obs[1], yaw))
        assert np.array_equal(env.reset(seed=seed)[0], obs)
    assert len({round(p[0], 9) for p in poses}) == 6 and len({round(p[2], 9) for p in poses}) == 6


def _terminated(env: H1Env) -> bool:
    mujoco.mj_forward(env.model, env.data)
    return TASK_RULES[env.task][1](env.quantities())


def test_termination_rules_on_constructed_states(envs: dict[str, H1Env]) -> None:
    for task, env in envs.items():
        keyframe_state(env)
        assert not _terminated(env), task
    for task in ("stand", "walk", "run"):
        env = envs[task]
        keyframe_state(env)
        env.data.qpos[2] = 0.15
        assert _terminated(env), task
    for task in ("stair", "slide"):
        env = envs[task]
        keyframe_state(env)
        pitch = math.radians(95)  # torso tilted past horizontal: zz = cos 95° < 0.1
        env.data.qpos[3:7] = (math.cos(pitch / 2), 0.0, math.sin(pitch / 2), 0.0)
        assert _terminated(env), task
        env.data.qpos[3:7] = (math.cos(math.radians(40)), 0.0, math.sin(math.radians(40)), 0.0)  # 80°: zz 0.17
        assert not _terminated(env), task
    for task in ("sit_simple", "sit_hard"):
        env = envs[task]
        keyframe_state(env)
        env.data.qpos[2] = 0.45
        assert _terminated(env), task
    for task in ("balance_simple", "balance_hard"):
        env = envs[task]
        keyframe_state(env)
        env.data.qpos[2] = 0.75
        assert _terminated(env), task
        keyframe_state(env)
        env.data.qpos[0:3] = (2.0, 0.0, 0.98)  # standing on the floor beside the board: a foot-floor contact
        assert _terminated(env) and env.quantities().balance_contact_fault, task
        keyframe_state(env)
        env.data.qpos[26:29] = (0.0, 3.0, 0.03)  # board lying on the floor away from the robot
        mujoco.mj_forward(env.model, env.data)
        assert env.quantities().balance_contact_fault, task
    env = envs["balance_hard"]
    keyframe_state(env)
    env.data.qpos[33:36] = (-0.1, 0.0, 1.9)  # the sphere against the robot's chest: sphere-robot contact
    mujoco.mj_forward(env.model, env.data)
    assert env.quantities().balance_contact_fault


def test_passive_behaviour(envs: dict[str, H1Env]) -> None:
    """Zero actions: stand falls and terminates within 2 s; sit_simple falls back into the chair."""
    env = envs["stand"]
    for seed in range(3):
        env.reset(seed=seed)
        steps, terminated, truncated = 0, False, False
        while not (terminated or truncated) and steps < 100:  # 100 steps = 2 s
            *_, terminated, truncated, _ = env.step(np.zeros(19))
            steps += 1
        assert terminated and not truncated, f"seed {seed}: still up after {steps * 0.02:.2f} s"
    env = envs["sit_simple"]
    env.reset(seed=0)
    total, steps, terminated, truncated = 0.0, 0, False, False
    while not (terminated or truncated):
        _, r, terminated, truncated, info = env.step(np.zeros(19))
        total += r
        steps += 1
    assert truncated and not terminated and steps == 1000
    assert 600 <= total <= 700
    assert info["sitting"] > 0.9 and 0.5 <= env.data.qpos[2] <= 0.8


def test_progress(envs: dict[str, H1Env]) -> None:
    for task, env in envs.items():
        spec = tasks.get_task("humanoid", task)
        keyframe_state(env)
        obs = env._obs()
        p = spec.progress(np.stack([obs, obs]))  # type: ignore[misc]
        assert p.shape == (2,) and np.all((0 <= p) & (p <= 1))
        lying = obs.copy()
        lying[2] = 0.12
        lying[3:7] = (math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0)
        assert spec.progress(lying) < 0.05, task  # type: ignore[misc]
    stand = tasks.get_task("humanoid", "stand").progress
    walk = tasks.get_task("humanoid", "walk").progress
    keyframe_state(envs["walk"])
    obs = envs["walk"]._obs()
    assert stand(obs) == pytest.approx(1.0)  # type: ignore[misc]
    moving = obs.copy()
    moving[26] = 1.0
    assert walk(obs) == 0.0 and walk(moving) == pytest.approx(1.0)  # type: ignore[misc]
    seated = envs["sit_simple"]._obs().copy()
    seated[0:3] = (-0.25, 0.0, 0.70)
    assert tasks.get_task("humanoid", "sit_simple").progress(seated) == pytest.approx(1.0)  # type: ignore[misc]
