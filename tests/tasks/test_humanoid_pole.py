"""Pole (HumanoidBench ``h1-pole-v0``, spec section 1b): scene, reward, collision discount, registration, a run."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import gymnasium
import mujoco
import numpy as np
import pytest

import tasks
from experiments.grids import GRIDS
from harness.cli import main
from tasks.humanoid import catalog, scenes
from tasks.humanoid import rewards as R
from tasks.humanoid.env import H1Env

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def env() -> H1Env:
    return H1Env("pole", seed=0)


def keyframe_state(env: H1Env) -> None:
    mujoco.mj_resetData(env.model, env.data)
    env.data.qpos[:] = scenes.keyframe_qpos("pole")
    mujoco.mj_forward(env.model, env.data)


def quantities(**overrides: object) -> R.Quantities:
    base: dict[str, object] = dict(
        head_height=1.7, torso_upright=1.0, left_foot_height=0.02, right_foot_height=0.02, imu_height=1.25,
        pelvis_pos=np.array([0.0, 0.0, 0.98]), com_velocity=np.zeros(3), actuator_forces=np.zeros(19),
    )
    base.update(overrides)
    return R.Quantities(**base)  # type: ignore[arg-type]


def _pairs(env: H1Env) -> list[tuple[str, str]]:
    """(geom, body of the other geom) of every active contact, pole/floor geom first where there is one."""
    m, d = env.model, env.data
    out = []
    for g1, g2 in d.contact.geom:
        a, b = (g1, g2) if m.geom_bodyid[g1] == 0 else (g2, g1)
        out.append((m.geom(a).name, m.body(m.geom_bodyid[b]).name))
    return out


# --- scene ------------------------------------------------------------------------------------------------

def test_poles_and_barriers(env: H1Env) -> None:
    m = env.model
    poles = [i for i in range(m.ngeom) if scenes.is_pole(m.geom(i).name)]
    assert len(poles) == 144 == len(scenes.pole_positions())
    for i in poles:
        assert m.geom_type[i] == mujoco.mjtGeom.mjGEOM_CYLINDER and m.geom_bodyid[i] == 0  # static
        assert tuple(m.geom_size[i, :2]) == pytest.approx((0.05, 1.0)) and m.geom_pos[i, 2] == pytest.approx(1.0)
        assert tuple(m.geom_rgba[i]) == pytest.approx((0.5, 0.5, 0.5, 1.0))
        assert m.geom_contype[i] and m.geom_conaffinity[i]
    xy = {m.geom(i).name: tuple(m.geom_pos[i, :2]) for i in poles}
    assert xy["pole_1_0"] == pytest.approx((1.0, -2.25)) and xy["pole_1_3"] == pytest.approx((1.0, 2.25))
    assert xy["pole_2_1"] == pytest.approx((2.0, 0.0)) and xy["pole_2_2"] == pytest.approx((2.0, 1.5))
    assert xy["pole_41_1"] == pytest.approx((41.0, -0.75))
    assert "pole_2_3" not in xy and "pole_42_0" not in xy and "pole_0_0" not in xy
    rows = sorted({x for x, _ in xy.values()})
    assert rows == pytest.approx([float(i) for i in range(1, 42)])
    assert sorted(y for x, y in xy.values() if x == 7.0) == pytest.approx([-2.25, -0.75, 0.75, 2.25])
    assert sorted(y for x, y in xy.values() if x == 8.0) == pytest.approx([-1.5, 0.0, 1.5])
    for name, centre, half in (("pole_barrier_left", (20, 3.15, 1), (20.75, 0.15, 1)),
                               ("pole_barrier_right", (20, -3.15, 1), (20.75, 0.15, 1)),
                               ("pole_barrier_back", (-0.6, 0, 1), (0.15, 3, 1))):
        g = m.geom(name)
        assert g.type[0] == mujoco.mjtGeom.mjGEOM_BOX and not scenes.is_pole(name)
        assert tuple(g.pos) == pytest.approx(centre) and tuple(g.size) == pytest.approx(half)
        assert g.rgba[3] == pytest.approx(0.2)
    assert m.geom(0).name == "floor" and m.nq + m.nv == 51


def test_reset_keyframe_and_obs_as_walk(env: H1Env) -> None:
    assert np.array_equal(scenes.keyframe_qpos("pole"), scenes.keyframe_qpos("walk"))
    obs, _ = env.reset(seed=5)
    walk_obs, _ = H1Env("walk", seed=5).reset()
    assert obs.shape == (51,) and np.array_equal(obs, walk_obs)


# --- the collision discount on real contacts ---------------------------------------------------------------

def test_standing_on_the_floor_is_no_collision(env: H1Env) -> None:
    keyframe_state(env)
    pairs = _pairs(env)
    assert pairs and all(g == "floor" for g, _ in pairs)  # the feet touch the floor, nothing touches a pole
    q = env.quantities()
    assert not q.pole_collision
    assert R.pole_reward(q)["collision_discount"] == 1.0


def test_hand_in_a_pole_gives_the_discount(env: H1Env) -> None:
    keyframe_state(env)
    m, d = env.model, env.data
    d.qpos[m.jnt_qposadr[m.joint("left_shoulder_roll").id]] = 1.5  # the left arm raised away from the body
    mujoco.mj_forward(m, d)
    elbow = m.body("left_elbow_link").id
    hand = max((i for i in range(m.ngeom) if m.geom_bodyid[i] == elbow and m.geom_contype[i]),
               key=lambda i: d.geom_xpos[i, 1])  # the forearm's outermost collision geom
    offset = d.geom_xpos[hand, :2] - d.qpos[:2]
    d.qpos[:2] = np.array([1.0, 0.75]) - offset  # that geom's centre on pole_1_2's axis
    mujoco.mj_forward(m, d)
    pairs = _pairs(env)
    assert ("pole_1_2", "left_elbow_link") in pairs
    assert {p for p in pairs if p[0] != "floor"} == {("pole_1_2", "left_elbow_link")}  # only the hand touches
    q = env.quantities()
    assert q.pole_collision
    terms = R.pole_reward(q)
    assert terms["collision_discount"] == 0.1
    undiscounted = 0.5 * terms["small_control"] * terms["standing"] * terms["upright"] + 0.5 * terms["move"]
    assert terms["reward"] == pytest.approx(0.1 * undiscounted)


def test_torso_in_a_pole_gives_the_discount(env: H1Env) -> None:
    keyframe_state(env)
    env.data.qpos[:2] = (2.0, 0.0)  # pole_2_1 runs through the pelvis and torso
    mujoco.mj_forward(env.model, env.data)
    assert ("pole_2_1", "torso_link") in _pairs(env)
    assert env.quantities().pole_collision


def test_discount_on_the_menagerie_model_too() -> None:
    other = H1Env("pole", seed=0, h1_model="menagerie")
    keyframe_state(other)
    assert not other.quantities().pole_collision
    other.data.qpos[:2] = (2.0, 0.0)
    mujoco.mj_forward(other.model, other.data)
    assert other.quantities().pole_collision


def test_step_reports_the_discount(env: H1Env) -> None:
    env.reset(seed=0)
    *_, info = env.step(np.zeros(19))
    assert info["collision_discount"] == 1.0
    env.reset(seed=0)
    env.data.qpos[:2] = (2.0, 0.0)
    mujoco.mj_forward(env.model, env.data)
    _, reward, *_, info = env.step(np.zeros(19))
    assert info["collision_discount"] == 0.1 and reward <= 0.1


# --- the pure functions ------------------------------------------------------------------------------------

def test_pole_collision_reads_contact_pairs_vectorised() -> None:
    floor, poles, robot = 3, np.array([10, 11, 12]), 40  # the floor found by name: not assumed to be geom 0
    assert not R.pole_collision(np.zeros((0, 2), dtype=int), poles, floor)
    assert not R.pole_collision(np.array([[3, 40], [10, 3], [3, 12]]), poles, floor)  # pole-floor only
    assert R.pole_collision(np.array([[3, 40], [40, 11]]), poles, floor)
    assert R.pole_collision(np.array([[12, 40]]), poles, floor)
    assert R.pole_collision(np.array([[0, 10]]), poles, floor)  # geom 0 is not the floor here
    assert not R.pole_collision(np.array([[robot, 41]]), poles, floor)
    assert R.collision_discount(True) == 0.1 and R.collision_discount(False) == 1.0


def test_pole_reward_against_hand_computed_values() -> None:
    forces = np.full(19, 5.0)  # quadratic: 1 - (5/10)^2 = 0.75 each, small_control (4 + 0.75) / 5
    q = quantities(head_height=1.5, torso_upright=0.5, com_velocity=np.array([0.5, 0.3, 0.0]),
                   actuator_forces=forces)
    small, stand = 0.95, 0.1 ** ((0.15 / 0.4125) ** 2)  # gaussian: 0.1 at one margin (1.65 / 4) below 1.65
    up, move = 1.0 - 0.4 / 1.9, (5 * 0.5 + 1) / 6  # linear ramps: (0.9 - 0.5) / 1.9, vx 0.5 of 1 m/s
    terms = R.pole_reward(q)
    assert (terms["small_control"], terms["standing"], terms["upright"], terms["move"]) == pytest.approx(
        (small, stand, up, move))
    assert stand == pytest.approx(0.7375, abs=1e-4)
    expected = 0.5 * small * stand * up + 0.5 * move
    assert terms["reward"] == pytest.approx(expected) and terms["collision_discount"] == 1.0
    hit = R.pole_reward(quantities(head_height=1.5, torso_upright=0.5, com_velocity=np.array([0.5, 0.3, 0.0]),
                                   actuator_forces=forces, pole_collision=True))
    assert hit["reward"] == pytest.approx(0.1 * expected)
    assert R.pole_reward(quantities(com_velocity=np.array([1.0, 0, 0])))["reward"] == pytest.approx(1.0)
    assert R.pole_reward(quantities())["reward"] == pytest.approx(0.5 + 0.5 / 6)  # standing still: move = 1/6
    fallen = quantities(head_height=0.2, torso_upright=-1.0, com_velocity=np.array([2.0, 0, 0]))
    assert R.pole_reward(fallen)["reward"] == pytest.approx(0.5, abs=1e-6)  # move alone still pays half


def test_termination_at_half_a_metre() -> None:
    _, done = R.TASK_RULES["pole"]
    assert done(quantities(pelvis_pos=np.array([0.0, 0.0, 0.49])))
    assert not done(quantities(pelvis_pos=np.array([0.0, 0.0, 0.51])))


# --- registration, grid, reference -------------------------------------------------------------------------

def test_registration() -> None:
    spec = tasks.get_task("humanoid", "pole")
    assert (spec.prompt, spec.success_bar, spec.paper_budget, spec.episode_steps, spec.obs_dim) == (
        "a humanoid robot walking forward through a forest of poles", 700.0, 10_000_000, 1000, 51)
    assert (spec.title, spec.group, spec.metric, spec.max_return) == ("Pole", "dynamic", "return", 1000.0)
    assert spec.extra == {"gym_id": "mvr/h1-pole-v0", "humanoidbench_id": "h1-pole-v0"}
    assert list(spec.camera_rig.names()) == ["az000", "az090", "az180", "az270", "cam_default"]
    assert spec.camera_rig.default_views == ("az000", "az090", "az180", "az270")
    assert spec.order == max(s.order for s in tasks.suite_tasks("humanoid"))  # after Table 1's nine
    assert catalog.TABLE_ORDER[:9] == catalog.TABLE1_TASKS and catalog.TABLE_ORDER[-1] == "pole"
    assert spec.progress is not None
    env = gymnasium.make("mvr/h1-pole-v0")
    obs, _ = env.reset(seed=1)
    assert obs.shape == (51,) and env.spec is not None and env.spec.max_episode_steps == 1000
    env.close()


def test_list_tasks_shows_ten(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["list", "tasks", "--suite", "humanoid"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 10 and lines[-1].startswith("humanoid/pole")


def test_occlusion_grid() -> None:
    grid = GRIDS["occlusion-pole"]
    assert grid.source == "tab:occlusion_pole"
    (block,) = grid.blocks
    assert (block.suites, block.tasks, block.methods, block.seeds) == (("humanoid",), ("pole",),
                                                                       ("task-only", "mvr"), (0, 1, 2))
    for name in ("main", "furl"):  # Table 1's grids keep the nine tasks
        assert all("pole" not in b.tasks and b.tasks for b in GRIDS[name].blocks if b.suites == ("humanoid",))


def test_list_grids_shows_the_occlusion_grid(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sweep", "--list-grids"]) == 0
    line = next(ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("occlusion-pole"))
    assert line.split()[1] == "6" and "tab:occlusion_pole" in line


def test_reference_notes() -> None:
    ref = json.loads((ROOT / "reports/references/paper-pole.json").read_text())
    assert [r["task"] for r in ref["rows"]] == ["pole"]
    assert any("tenth task" in n for n in ref["notes"])
    assert any("No other reference table" in n for n in ref["notes"])


# --- a short run -------------------------------------------------------------------------------------------

def test_task_only_run_on_pole_completes_with_evaluation(tmp_path: Path) -> None:
    rc = main(["run", "--method", "task-only", "--suite", "humanoid", "--task", "pole", "--steps", "2000",
               "--out", str(tmp_path), "--set", "agent.net_arch=32,32", "--set", "agent.learning_starts=500",
               "--set", "agent.batch_size=32", "--set", "agent.gradient_steps=1", "--set", "eval.episodes=1",
               "--set", "agent.buffer_size=5000", "--set", "log.progress=false", "--set", "log.tensorboard=false"])
    assert rc == 0
    (eval_csv,) = tmp_path.rglob("eval.csv")
    with eval_csv.open() as f:
        rows = list(csv.DictReader(f))
    assert rows and int(rows[-1]["step"]) == 2000
    meta = json.loads((eval_csv.parent / "meta.json").read_text())
    assert meta["task"]["suite_tasks"][-1] == "pole"
