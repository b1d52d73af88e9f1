"""Rewards and terminations of the humanoid tasks as pure functions of named physical quantities.

Every shaped term is dm_control's ``tolerance``; formulas and constants are HumanoidBench's
(``humanoid_bench/envs/basic_locomotion_envs.py`` and the task files, commit 791405f). Nothing here touches
MuJoCo: the env reads the quantities after each step and passes them in.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from dm_control.utils.rewards import tolerance

INF = float("inf")

STAND_HEIGHT = 1.65  # m, head height of a standing H1
BALANCE_HEAD_HEIGHT = 2.02  # m, the same on the 0.4 m board
WALK_SPEED, RUN_SPEED = 1.0, 5.0  # m/s
SIT_PELVIS_BAND = (0.68, 0.72)  # m
SIT_CHAIR_X_BAND = (-0.19, 0.19)  # m, pelvis x relative to the chair origin
SIT_POSTURE_BAND = (0.35, 0.45)  # m, head above the imu

POLE_COLLISION_DISCOUNT = 0.1  # pole: the reward's factor while a pole touches the robot

FALL_HEIGHT = 0.2  # m, pelvis z below which stand/walk/run end
SIT_FALL_HEIGHT = 0.5
POLE_FALL_HEIGHT = 0.5
BALANCE_FALL_HEIGHT = 0.8
TERRAIN_MIN_UPRIGHT = 0.1  # stair/slide end when the torso tilts past ~84°


@dataclass(frozen=True, slots=True)
class Quantities:
    """The physical quantities the rewards read, after one control step (see the spec's "Named quantities")."""

    head_height: float
    """z of site ``head`` [m]."""
    torso_upright: float
    """zz entry of ``torso_link``'s rotation matrix (cosine of the torso's tilt)."""
    left_foot_height: float
    right_foot_height: float
    imu_height: float
    """z of site ``imu`` on the torso [m]."""
    pelvis_pos: np.ndarray
    """qpos[0:3]: the pelvis (free joint) position [m]."""
    com_velocity: np.ndarray
    """Whole-robot centre-of-mass velocity, world frame [m/s] (pelvis ``subtreelinvel``)."""
    actuator_forces: np.ndarray
    """``data.actuator_force`` [N·m]."""
    chair_xy: tuple[float, float] = (0.0, 0.0)
    """x, y of the chair body origin (sit tasks) [m]."""
    balance_contact_fault: bool = False
    """A contact that ends a balance episode (see `balance_contact_fault`)."""
    pole_collision: bool = False
    """pole: an active contact between a pole and anything but the floor (see `pole_collision`)."""


# --- shared terms -------------------------------------------------------------------------------------

def standing(head_height: float, height: float = STAND_HEIGHT, margin: float = STAND_HEIGHT / 4) -> float:
    """1 with the head at ``height`` or above, gaussian below (0.1 at ``margin`` under it)."""
    return tolerance(head_height, bounds=(height, INF), margin=margin)


def upright(torso_zz: float, bound: float = 0.9, margin: float = 1.9) -> float:
    """1 above ``bound``, falling linearly to 0 at ``bound - margin``."""
    return tolerance(torso_zz, bounds=(bound, INF), margin=margin, sigmoid="linear", value_at_margin=0.0)


def small_control(actuator_forces: np.ndarray) -> float:
    """(4 + mean quadratic closeness of each force to 0 within 10 N·m) / 5, in [0.8, 1]."""
    per_actuator = tolerance(np.asarray(actuator_forces), margin=10.0, sigmoid="quadratic", value_at_margin=0.0)
    return (4.0 + float(np.mean(per_actuator))) / 5.0


def dont_move(com_velocity: np.ndarray) -> float:
    """Mean gaussian closeness of the horizontal COM velocity to 0 (0.1 at 2 m/s)."""
    return float(np.mean(tolerance(np.asarray(com_velocity[:2]), margin=2.0)))


def move(com_vx: float, speed: float) -> float:
    """(5 · linear ramp of the forward COM velocity up to ``speed`` + 1) / 6, in [1/6, 1]."""
    ramp = tolerance(com_vx, bounds=(speed, INF), margin=speed, sigmoid="linear", value_at_margin=0.0)
    return (5.0 * ramp + 1.0) / 6.0


def standing_clearance(head_height: float, left_foot_height: float, right_foot_height: float) -> float:
    """Stair/slide standing: the head 1.2 m or more above each foot (terrain-relative)."""
    return tolerance(head_height - left_foot_height, bounds=(1.2, INF), margin=0.45) * tolerance(
        head_height - right_foot_height, bounds=(1.2, INF), margin=0.45)


def sit(pelvis_pos: np.ndarray, chair_xy: tuple[float, float], head_height: float, imu_height: float,
        torso_zz: float) -> dict[str, float]:
    """The sit terms: pelvis height band, pelvis over the chair, head-above-imu posture, upright."""
    sitting = tolerance(float(pelvis_pos[2]), bounds=SIT_PELVIS_BAND, margin=0.2)
    on_chair = tolerance(float(pelvis_pos[0]) - chair_xy[0], bounds=SIT_CHAIR_X_BAND, margin=0.2) * tolerance(
        float(pelvis_pos[1]) - chair_xy[1], margin=0.1)
    posture = tolerance(head_height - imu_height, bounds=SIT_POSTURE_BAND, margin=0.3)
    upright_s = upright(torso_zz, bound=0.95, margin=0.9)
    return {"sitting": sitting, "on_chair": on_chair, "sitting_posture": posture, "upright": upright_s,
            "sit": (0.5 * sitting + 0.5 * on_chair) * upright_s * posture}


# --- task rewards: each returns the named terms and their product under "reward" -----------------------

def _locomotion(q: Quantities, speed: float) -> dict[str, float]:
    terms = {"small_control": small_control(q.actuator_forces), "standing": standing(q.head_height),
             "upright": upright(q.torso_upright), "move": move(float(q.com_velocity[0]), speed)}
    return {"reward": terms["small_control"] * terms["standing"] * terms["upright"] * terms["move"], **terms}


def stand_reward(q: Quantities) -> dict[str, float]:
    """small_control · standing · upright · dont_move."""
    terms = {"small_control": small_control(q.actuator_forces), "standing": standing(q.head_height),
             "upright": upright(q.torso_upright), "dont_move": dont_move(q.com_velocity)}
    return {"reward": terms["small_control"] * terms["standing"] * terms["upright"] * terms["dont_move"], **terms}


def walk_reward(q: Quantities) -> dict[str, float]:
    """small_control · standing · upright · move(1 m/s)."""
    return _locomotion(q, WALK_SPEED)


def run_reward(q: Quantities) -> dict[str, float]:
    """small_control · standing · upright · move(5 m/s)."""
    return _locomotion(q, RUN_SPEED)


def terrain_reward(q: Quantities) -> dict[str, float]:
    """Stair and slide: small_control · standing (above the feet) · upright (bound 0.5) · move(1 m/s)."""
    terms = {"small_control": small_control(q.actuator_forces),
             "standing": standing_clearance(q.head_height, q.left_foot_height, q.right_foot_height),
             "upright": upright(q.torso_upright, bound=0.5), "move": move(float(q.com_velocity[0]), WALK_SPEED)}
    return {"reward": terms["small_control"] * terms["standing"] * terms["upright"] * terms["move"], **terms}


def sit_reward(q: Quantities) -> dict[str, float]:
    """sit_simple and sit_hard: small_control · sit · dont_move."""
    terms = {"small_control": small_control(q.actuator_forces),
             **sit(q.pelvis_pos, q.chair_xy, q.head_height, q.imu_height, q.torso_upright),
             "dont_move": dont_move(q.com_velocity)}
    return {"reward": terms["small_control"] * terms["sit"] * terms["dont_move"], **terms}


def balance_reward(q: Quantities) -> dict[str, float]:
    """small_control · standing (head at 2.02 m, on the board) · upright · dont_move."""
    terms = {"small_control": small_control(q.actuator_forces),
             "standing": standing(q.head_height, height=BALANCE_HEAD_HEIGHT),
             "upright": upright(q.torso_upright), "dont_move": dont_move(q.com_velocity)}
    return {"reward": terms["small_control"] * terms["standing"] * terms["upright"] * terms["dont_move"], **terms}


def collision_discount(pole_collision: bool) -> float:
    """0.1 while a pole touches something other than the floor, else 1."""
    return POLE_COLLISION_DISCOUNT if pole_collision else 1.0


def pole_reward(q: Quantities) -> dict[str, float]:
    """(0.5 · small_control · standing · upright + 0.5 · move(1 m/s)) · collision_discount (h1-pole-v0)."""
    terms = {"small_control": small_control(q.actuator_forces), "standing": standing(q.head_height),
             "upright": upright(q.torso_upright), "move": move(float(q.com_velocity[0]), WALK_SPEED),
             "collision_discount": collision_discount(q.pole_collision)}
    stand_up = terms["small_control"] * terms["standing"] * terms["upright"]
    return {"reward": (0.5 * stand_up + 0.5 * terms["move"]) * terms["collision_discount"], **terms}


# --- contacts ------------------------------------------------------------------------------------------

def pole_collision(geom_pairs: np.ndarray, poles: np.ndarray, floor: int) -> bool:
    """True if a contact pairs a pole geom with any geom but the floor.

    ``geom_pairs`` is the (ncon, 2) array of active contact geom ids, ``poles`` the pole geom ids; the floor
    is found by name, not assumed geom 0. Vectorised over the contacts.
    """
    pairs = np.asarray(geom_pairs).reshape(-1, 2)
    is_pole = np.isin(pairs, np.asarray(poles))
    other = np.where(is_pole[:, 0], pairs[:, 1], pairs[:, 0])
    return bool(np.any(is_pole.any(axis=1) & (other != floor)))


# --- terminations --------------------------------------------------------------------------------------

def balance_contact_fault(geom_pairs: np.ndarray, floor: int, pivot: int, board: int) -> bool:
    """True if the pivot sphere touches anything but the floor or board, or the floor anything but the sphere.

    ``geom_pairs`` is the (ncon, 2) array of contact geom ids; the floor is found by name, not assumed geom 0.
    """
    pairs = np.asarray(geom_pairs).reshape(-1, 2)
    g1, g2 = pairs[:, 0], pairs[:, 1]
    pivot_other = np.where(g1 == pivot, g2, g1)
    pivot_bad = ((g1 == pivot) | (g2 == pivot)) & (pivot_other != floor) & (pivot_other != board)
    floor_other = np.where(g1 == floor, g2, g1)
    floor_bad = ((g1 == floor) | (g2 == floor)) & (floor_other != pivot)
    return bool(np.any(pivot_bad | floor_bad))


def fell(q: Quantities) -> bool:
    """stand/walk/run: pelvis below 0.2 m."""
    return float(q.pelvis_pos[2]) < FALL_HEIGHT


def tipped_over(q: Quantities) -> bool:
    """stair/slide: torso_upright below 0.1."""
    return q.torso_upright < TERRAIN_MIN_UPRIGHT


def fell_off_chair(q: Quantities) -> bool:
    """sit tasks: pelvis below 0.5 m."""
    return float(q.pelvis_pos[2]) < SIT_FALL_HEIGHT


def fell_below_half_metre(q: Quantities) -> bool:
    """pole: pelvis below 0.5 m."""
    return float(q.pelvis_pos[2]) < POLE_FALL_HEIGHT


def fell_off_board(q: Quantities) -> bool:
    """balance tasks: pelvis below 0.8 m, or a forbidden contact with the sphere or the floor."""
    return float(q.pelvis_pos[2]) < BALANCE_FALL_HEIGHT or q.balance_contact_fault


RewardFn = Callable[[Quantities], dict[str, float]]
TerminationFn = Callable[[Quantities], bool]

TASK_RULES: dict[str, tuple[RewardFn, TerminationFn]] = {
    "stand": (stand_reward, fell),
    "walk": (walk_reward, fell),
    "run": (run_reward, fell),
    "stair": (terrain_reward, tipped_over),
    "slide": (terrain_reward, tipped_over),
    "sit_simple": (sit_reward, fell_off_chair),
    "sit_hard": (sit_reward, fell_off_chair),
    "balance_simple": (balance_reward, fell_off_board),
    "balance_hard": (balance_reward, fell_off_board),
    "pole": (pole_reward, fell_below_half_metre),
}
"""Task name -> (reward terms, termination rule)."""
