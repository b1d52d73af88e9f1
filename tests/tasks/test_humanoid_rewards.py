"""Humanoid reward terms and termination rules against the spec's check values (no MuJoCo model needed)."""

from __future__ import annotations

import numpy as np
import pytest

from tasks.humanoid import rewards as R


def quantities(**overrides: object) -> R.Quantities:
    """A standing, still robot (all terms 1) with selected quantities replaced."""
    base: dict[str, object] = dict(
        head_height=1.7, torso_upright=1.0, left_foot_height=0.02, right_foot_height=0.02, imu_height=1.25,
        pelvis_pos=np.array([0.0, 0.0, 0.98]), com_velocity=np.zeros(3), actuator_forces=np.zeros(19),
    )
    base.update(overrides)
    return R.Quantities(**base)  # type: ignore[arg-type]


@pytest.mark.parametrize(("head", "expected"), [(1.5, 0.7375), (1.4, 0.4292), (1.2375, 0.1), (1.65, 1.0), (2.0, 1.0)])
def test_standing_check_values(head: float, expected: float) -> None:
    assert R.standing(head) == pytest.approx(expected, abs=1e-4)


@pytest.mark.parametrize(("zz", "expected"), [(0.5, 0.7895), (0.0, 0.5263), (-1.0, 0.0), (0.9, 1.0), (1.0, 1.0)])
def test_upright_check_values(zz: float, expected: float) -> None:
    assert R.upright(zz) == pytest.approx(expected, abs=1e-4)


def test_small_control_bounds_and_shape() -> None:
    assert R.small_control(np.zeros(19)) == pytest.approx(1.0)
    assert R.small_control(np.full(19, 500.0)) == pytest.approx(0.8)  # far outside the 10 N·m margin
    assert R.small_control(np.full(19, -5.0)) == pytest.approx(0.8 + 0.2 * (1 - 0.25))  # quadratic: 1 - (5/10)^2
    forces = np.random.default_rng(0).normal(0.0, 30.0, (200, 19))
    values = [R.small_control(f) for f in forces]
    assert 0.8 <= min(values) and max(values) <= 1.0


def test_dont_move_and_move() -> None:
    assert R.dont_move(np.zeros(3)) == pytest.approx(1.0)
    assert R.dont_move(np.array([2.0, 0.0, 5.0])) == pytest.approx((0.1 + 1.0) / 2)  # z ignored; 0.1 at margin
    assert R.move(1.0, 1.0) == pytest.approx(1.0)
    assert R.move(3.0, 1.0) == pytest.approx(1.0)
    assert R.move(0.0, 1.0) == pytest.approx(1 / 6)
    assert R.move(-2.0, 5.0) == pytest.approx(1 / 6)
    assert R.move(2.5, 5.0) == pytest.approx((5 * 0.5 + 1) / 6)


def test_terrain_and_balance_terms() -> None:
    assert R.standing_clearance(1.4, 0.2, 0.2) == pytest.approx(1.0)
    assert R.standing_clearance(1.2, 0.45, 0.0) == pytest.approx(0.1)  # 0.45 m short of 1.2 m over one foot
    assert R.upright(0.5, bound=0.5) == pytest.approx(1.0)
    assert R.upright(0.5 - 0.95, bound=0.5) == pytest.approx(0.5)
    assert R.standing(2.02, height=R.BALANCE_HEAD_HEIGHT) == pytest.approx(1.0)
    assert R.standing(2.02 - 0.4125, height=R.BALANCE_HEAD_HEIGHT) == pytest.approx(0.1)


def test_sit_terms() -> None:
    seated = R.sit(np.array([-0.25, 0.0, 0.70]), (-0.25, 0.0), head_height=1.10, imu_height=0.70, torso_zz=1.0)
    assert seated["sit"] == pytest.approx(1.0)
    low = R.sit(np.array([-0.25 + 0.39, 0.1, 0.48]), (-0.25, 0.0), head_height=0.75, imu_height=0.70, torso_zz=0.5)
    assert low["sitting"] == pytest.approx(0.1)  # 0.2 m below the band
    assert low["on_chair"] == pytest.approx(0.1 * 0.1)  # x 0.2 past the band, y 0.1 off
    assert low["sitting_posture"] == pytest.approx(0.1)  # 0.05 m, 0.3 m under the band
    assert low["upright"] == pytest.approx(0.5)  # linear: (0.95 - 0.5) / 0.9 of the way down
    assert low["sit"] == pytest.approx((0.5 * 0.1 + 0.5 * 0.01) * 0.5 * 0.1)


@pytest.mark.parametrize("task", [t for t in R.TASK_RULES if t != "pole"])  # pole's is a sum: test_humanoid_pole
def test_task_reward_is_product_of_terms_in_unit_range(task: str) -> None:
    reward_fn, _ = R.TASK_RULES[task]
    rng = np.random.default_rng(1)
    for _ in range(20):
        q = quantities(head_height=rng.uniform(0.3, 2.2), torso_upright=rng.uniform(-1, 1),
                       com_velocity=rng.normal(0, 2, 3), actuator_forces=rng.normal(0, 20, 19),
                       pelvis_pos=rng.uniform([-1, -1, 0.3], [1, 1, 1.4]), imu_height=rng.uniform(0.3, 1.5))
        terms = reward_fn(q)
        factors = ({"small_control", "sit", "dont_move"} if task.startswith("sit")
                   else {"small_control", "standing", "upright", "move", "dont_move"} & set(terms))
        assert len(factors) in (3, 4)
        assert terms["reward"] == pytest.approx(float(np.prod([terms[k] for k in factors])))
        assert 0.0 <= terms["reward"] <= 1.0


def test_ideal_quantities_give_full_reward() -> None:
    assert R.stand_reward(quantities())["reward"] == pytest.approx(1.0)
    assert R.walk_reward(quantities(com_velocity=np.array([1.2, 0.0, 0.0])))["reward"] == pytest.approx(1.0)
    assert R.run_reward(quantities(com_velocity=np.array([1.0, 0.0, 0.0])))["reward"] == pytest.approx(
        (5 * 0.2 + 1) / 6)
    seated = quantities(pelvis_pos=np.array([-0.25, 0.0, 0.7]), head_height=1.1, imu_height=0.7, chair_xy=(-0.25, 0))
    assert R.sit_reward(seated)["reward"] == pytest.approx(1.0)
    assert R.balance_reward(quantities(head_height=2.1))["reward"] == pytest.approx(1.0)


def test_terminations() -> None:
    standing = quantities()
    for task, (_, done) in R.TASK_RULES.items():
        pelvis_z = 1.38 if task.startswith("balance") else 0.98
        assert not done(quantities(pelvis_pos=np.array([0.0, 0.0, pelvis_z]))), task
    assert R.fell(quantities(pelvis_pos=np.array([0.0, 0.0, 0.19])))
    assert not R.fell(quantities(pelvis_pos=np.array([0.0, 0.0, 0.21]), torso_upright=-1.0))
    assert R.tipped_over(quantities(torso_upright=0.09)) and not R.tipped_over(standing)
    assert not R.tipped_over(quantities(torso_upright=0.11, pelvis_pos=np.array([0.0, 0.0, 0.1])))
    assert R.fell_off_chair(quantities(pelvis_pos=np.array([0.0, 0.0, 0.49])))
    assert not R.fell_off_chair(quantities(pelvis_pos=np.array([0.0, 0.0, 0.51])))
    assert R.fell_off_board(quantities(pelvis_pos=np.array([0.0, 0.0, 0.79])))
    assert R.fell_off_board(quantities(pelvis_pos=np.array([0.0, 0.0, 1.38]), balance_contact_fault=True))


def test_balance_contact_rules() -> None:
    floor, pivot, board, foot, hand = 0, 60, 59, 16, 40
    fault = R.balance_contact_fault
    allowed = np.array([[floor, pivot], [pivot, board], [board, foot], [foot, board], [board, pivot]])
    assert not fault(allowed, floor, pivot, board)
    assert not fault(np.zeros((0, 2), int), floor, pivot, board)
    for bad in ([floor, foot], [foot, floor], [floor, board], [pivot, hand], [hand, pivot]):
        assert fault(np.vstack([allowed, bad]), floor, pivot, board), bad
    assert fault(np.array([[5, pivot]]), floor=5 + 100, pivot=pivot, board=board)  # the floor is an id, not 0
