"""The ten task scenes composed in code around the H1: floor, light, sky, stairs, slides, chair, board, poles.

Geometry, masses and physics options follow HumanoidBench's task scenes and options (``carlosferrazza/humanoid-bench``
at commit 791405f; the scenes are composed here, not copied).
World geoms are added to the world body, so the floor is geom 0 as in HumanoidBench; the rewards
still find it by name. Free objects are added after the robot, so ``qpos`` is robot first.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import cache

import mujoco
import numpy as np

from tasks.humanoid.catalog import check_task
from tasks.humanoid.robot import DEFAULT_H1_MODEL, STAND_JOINTS, ankle_mesh_path, h1_spec

FLOOR = "floor"
CHAIR = "chair"
BOARD, BOARD_GEOM = "stand_board", "stand_board_collision"
PIVOT, PIVOT_GEOM = "rolling_pivot", "pivot_sphere_collision"

# Stairs: four pyramids of five 0.18 m boxes whose x half-lengths shrink by one 0.6 m tread per step.
STAIR_X = (3.2, 9.2, 15.2, 21.2)
STAIR_RISER = 0.18
STAIR_HALF_X = (2.7, 2.1, 1.5, 0.9, 0.3)
STAIR_HALF_Y = 5.0
# Invisible walls: (name, centre, half-size) [m].
STAIR_WALLS = (
    ("stair_wall_left", (13.5, 5.05, 2.0), (15.5, 0.1, 2.0)),
    ("stair_wall_right", (13.5, -5.05, 2.0), (15.5, 0.1, 2.0)),
    ("stair_wall_back", (-2.1, 0.0, 2.0), (0.1, 7.25, 2.0)),
)
# Slides: one triangular prism (5 m up to a 1.75 m ridge, 5 m down, 10 m wide), repeated every 10 m.
SLIDE_PRISM = ((0.3, -5.0, 0.0), (0.3, 5.0, 0.0), (5.3, -5.0, 1.75), (5.3, 5.0, 1.75), (10.3, -5.0, 0.0),
               (10.3, 5.0, 0.0))
SLIDE_X = tuple(10.0 * i for i in range(9))
SLIDE_WALLS = (
    ("slide_wall_left", (48.85, 5.15, 4.0), (53.0, 0.15, 4.0)),
    ("slide_wall_right", (48.85, -5.15, 4.0), (53.0, 0.15, 4.0)),
    ("slide_wall_back", (-4.0, 0.0, 4.0), (0.15, 5.15, 4.0)),
)
# Chair: collision boxes (centre, half-size) in the chair frame; explicit mass and COM.
CHAIR_POS = (-0.25, 0.0, 0.0)
CHAIR_SEAT = ((0.0, 0.0, 0.2375), (0.21, 0.21, 0.2375))  # seat top at z = 0.475
CHAIR_BACK = ((-0.23, 0.0, 0.65), (0.02, 0.21, 0.2))
CHAIR_MASS, CHAIR_COM = 15.748, (-0.059, 0.0, 0.480)
# Balance: a 19.8 kg board on a 20.58 kg sphere of radius 0.17 m.
BOARD_HALF, BOARD_Z, BOARD_MASS = (0.15, 0.55, 0.03), 0.37, 19.8
PIVOT_RADIUS, PIVOT_MASS = 0.17, 20.58
# h1_model='humanoidbench': the props' inertials of HumanoidBench's compiled model (section 3b), body frame:
# mass [kg], ipos [m], iquat, diagonal inertia [kg·m²]. The menagerie option keeps the values above.
HB_PROP_INERTIALS: dict[str, tuple[float, tuple[float, ...], tuple[float, ...], tuple[float, ...]]] = {
    CHAIR: (15.748, (-0.0591212, 0.0, 0.4796647), (0.9493954, 0.0, -0.3140832, 0.0), (1.0244853, 0.925289, 0.5463976)),
    BOARD: (19.8, (0.0, 0.0, 0.0), (0.5, 0.5, -0.5, 0.5), (2.145, 2.00244, 0.15444)),
    PIVOT: (20.5795, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.2378993, 0.2378993, 0.2378993)),
}

# Poles: 41 rows of static vertical cylinders, row i at x = i m; odd rows at y = ±0.75, ±2.25, even rows at
# y = 0, ±1.5 (144 poles, named pole_<row>_<k>), fenced by translucent barriers (name, centre, half-size).
POLE_ROWS = 41
POLE_RADIUS, POLE_HALF_HEIGHT = 0.05, 1.0  # m; centred at z = 1, so they stand on the floor
POLE_Y_ODD, POLE_Y_EVEN = (-2.25, -0.75, 0.75, 2.25), (-1.5, 0.0, 1.5)
POLE_PREFIX = "pole_"
POLE_RGBA = (0.5, 0.5, 0.5, 1.0)
POLE_BARRIER_RGBA = (0.5, 0.5, 0.5, 0.2)
POLE_BARRIERS = (
    ("pole_barrier_left", (20.0, 3.15, 1.0), (20.75, 0.15, 1.0)),
    ("pole_barrier_right", (20.0, -3.15, 1.0), (20.75, 0.15, 1.0)),
    ("pole_barrier_back", (-0.6, 0.0, 1.0), (0.15, 3.0, 1.0)),
)

# Keyframe pelvis positions and object poses (spec section 0, "Keyframes").
PELVIS_STAND = (0.0, 0.0, 0.98)
PELVIS_BALANCE = (-0.1, 0.0, 1.38)
IDENTITY_QUAT = (1.0, 0.0, 0.0, 0.0)

INVISIBLE = (0.0, 0.0, 0.0, 0.0)
HIDDEN_GROUP = 3  # not drawn by MuJoCo's default visual options


def box_inertia(mass: float, half: Sequence[float]) -> tuple[float, float, float]:
    """Principal moments [kg·m²] of a uniform solid box of the given half-sizes."""
    x, y, z = (2.0 * h for h in half)
    return (mass * (y * y + z * z) / 12.0, mass * (x * x + z * z) / 12.0, mass * (x * x + y * y) / 12.0)


def chair_inertia() -> tuple[float, float, float]:
    """Diagonal inertia [kg·m²] of the chair about its COM.

    The spec gives mass and COM only (HumanoidBench's came from its visual mesh); we use the two collision
    boxes at uniform density, taken about the spec's COM (parallel-axis theorem, off-diagonal dropped).
    """
    parts = [(c, h, 8.0 * h[0] * h[1] * h[2]) for c, h in (CHAIR_SEAT, CHAIR_BACK)]
    volume = sum(v for *_, v in parts)
    total = np.zeros(3)
    for centre, half, vol in parts:
        m = CHAIR_MASS * vol / volume
        d = np.asarray(centre) - np.asarray(CHAIR_COM)
        total += np.asarray(box_inertia(m, half)) + m * (d @ d - d * d)
    return float(total[0]), float(total[1]), float(total[2])


def set_physics_options(spec: mujoco.MjSpec) -> None:
    """HumanoidBench's solver settings: 2 ms Euler steps, Newton, 100/50 iterations, eulerdamp on."""
    opt = spec.option
    opt.timestep = 0.002
    opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    opt.solver = mujoco.mjtSolver.mjSOL_NEWTON
    opt.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
    opt.iterations = 100
    opt.ls_iterations = 50
    opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_EULERDAMP)


def add_world(spec: mujoco.MjSpec) -> None:
    """Grey checker floor (20 x 20 m visual half-size), a directional light from above, a grey sky."""
    spec.add_texture(name="skybox", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT, rgb1=(0.65, 0.65, 0.65), rgb2=(0.25, 0.25, 0.25),
                     width=512, height=3072)
    spec.add_texture(name="floor_checker", type=mujoco.mjtTexture.mjTEXTURE_2D,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, rgb1=(0.45, 0.45, 0.45), rgb2=(0.35, 0.35, 0.35),
                     mark=mujoco.mjtMark.mjMARK_EDGE, markrgb=(0.6, 0.6, 0.6), width=300, height=300)
    floor_mat = spec.add_material(name="floor", texrepeat=(5.0, 5.0), texuniform=True, reflectance=0.1)
    floor_mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "floor_checker"
    spec.add_material(name="terrain", rgba=(0.55, 0.55, 0.6, 1.0))
    spec.add_material(name="wood", rgba=(0.55, 0.35, 0.2, 1.0))
    spec.add_material(name="board", rgba=(0.75, 0.6, 0.4, 1.0))
    spec.add_material(name="pivot", rgba=(0.3, 0.4, 0.7, 1.0))

    spec.worldbody.add_geom(name=FLOOR, type=mujoco.mjtGeom.mjGEOM_PLANE, size=(20.0, 20.0, 0.1), material="floor")
    spec.worldbody.add_light(name="top", pos=(0.0, 0.0, 10.0), dir=(0.0, 0.0, -1.0), directional=True,
                             diffuse=(0.7, 0.7, 0.7), specular=(0.2, 0.2, 0.2))
    spec.visual.headlight.ambient = (0.3, 0.3, 0.3)
    spec.visual.headlight.diffuse = (0.5, 0.5, 0.5)
    spec.visual.global_.fovy = 45.0


def _add_walls(spec: mujoco.MjSpec, walls: Sequence[tuple[str, tuple[float, ...], tuple[float, ...]]]) -> None:
    for name, centre, half in walls:  # collision only: transparent and in a hidden group
        spec.worldbody.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, pos=centre, size=half, rgba=INVISIBLE,
                                group=HIDDEN_GROUP)


def add_stairs(spec: mujoco.MjSpec) -> None:
    """Four static step pyramids (0.18 m risers, 0.6 m treads, five up and five down) and the walls."""
    for i, x in enumerate(STAIR_X):
        for k, half_x in enumerate(STAIR_HALF_X):
            spec.worldbody.add_geom(
                name=f"stair{i}_step{k}", type=mujoco.mjtGeom.mjGEOM_BOX, material="terrain",
                pos=(x, 0.0, STAIR_RISER * (k + 0.5)), size=(half_x, STAIR_HALF_Y, STAIR_RISER / 2),
            )
    _add_walls(spec, STAIR_WALLS)


def add_slides(spec: mujoco.MjSpec) -> None:
    """Nine static triangular prisms (19.29° slopes up to 1.75 m) and the walls."""
    spec.add_mesh(name="slide_prism", uservert=np.asarray(SLIDE_PRISM).ravel().tolist())
    for i, x in enumerate(SLIDE_X):
        spec.worldbody.add_geom(name=f"slide{i}", type=mujoco.mjtGeom.mjGEOM_MESH, meshname="slide_prism",
                                pos=(x, 0.0, 0.0), material="terrain")
    _add_walls(spec, SLIDE_WALLS)


def add_chair(spec: mujoco.MjSpec, *, free: bool) -> None:
    """The chair behind the robot: static (welded to the world) or on a free joint; explicit inertial."""
    chair = spec.worldbody.add_body(name=CHAIR, pos=CHAIR_POS)
    if free:
        chair.add_freejoint(name="chair_root")
    chair.explicitinertial = True
    chair.mass, chair.ipos, chair.inertia = CHAIR_MASS, CHAIR_COM, chair_inertia()
    for name, (centre, half) in (("chair_seat", CHAIR_SEAT), ("chair_back", CHAIR_BACK)):
        chair.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, pos=centre, size=half, material="wood", mass=0.0)


def add_balance(spec: mujoco.MjSpec, *, free_pivot: bool) -> None:
    """The free balance board resting on the pivot sphere (fixed, or free to roll)."""
    board = spec.worldbody.add_body(name=BOARD, pos=(0.0, 0.0, BOARD_Z))
    board.add_freejoint(name="stand_board_root")
    board.explicitinertial = True
    # ipos must be set for MjSpec to take an explicit inertial (it defaults to 'unset').
    board.mass, board.ipos, board.inertia = BOARD_MASS, (0.0, 0.0, 0.0), box_inertia(BOARD_MASS, BOARD_HALF)
    board.add_geom(name=BOARD_GEOM, type=mujoco.mjtGeom.mjGEOM_BOX, size=BOARD_HALF, material="board", mass=0.0)

    pivot = spec.worldbody.add_body(name=PIVOT, pos=(0.0, 0.0, PIVOT_RADIUS))
    if free_pivot:
        pivot.add_freejoint(name="rolling_pivot_root")
    pivot.explicitinertial = True
    pivot.mass, pivot.ipos, pivot.inertia = PIVOT_MASS, (0.0, 0.0, 0.0), (0.4 * PIVOT_MASS * PIVOT_RADIUS**2,) * 3
    pivot.add_geom(name=PIVOT_GEOM, type=mujoco.mjtGeom.mjGEOM_SPHERE, size=(PIVOT_RADIUS, 0.0, 0.0),
                   material="pivot", mass=0.0)


def pole_positions() -> list[tuple[str, float, float]]:
    """(name, x, y) of every pole, row by row: ``pole_<row>_<k>`` with row 1..41 and k from -y to +y."""
    return [(f"{POLE_PREFIX}{row}_{k}", float(row), y) for row in range(1, POLE_ROWS + 1)
            for k, y in enumerate(POLE_Y_ODD if row % 2 else POLE_Y_EVEN)]


def is_pole(geom_name: str) -> bool:
    """Whether a geom name is one of the poles (not a barrier)."""
    return geom_name.startswith(POLE_PREFIX) and not geom_name.startswith("pole_barrier")


def add_poles(spec: mujoco.MjSpec) -> None:
    """The forest: 144 static grey cylinders (radius 0.05 m, 2 m tall) and three translucent barriers."""
    for name, x, y in pole_positions():
        spec.worldbody.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_CYLINDER, pos=(x, y, POLE_HALF_HEIGHT),
                                size=(POLE_RADIUS, POLE_HALF_HEIGHT, 0.0), rgba=POLE_RGBA)
    for name, centre, half in POLE_BARRIERS:
        spec.worldbody.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, pos=centre, size=half,
                                rgba=POLE_BARRIER_RGBA)


def keyframe_qpos(task: str) -> np.ndarray:
    """The task's reset keyframe: robot (pelvis pos, quat, 19 joints), then free objects (pos, quat)."""
    check_task(task)
    pelvis = PELVIS_BALANCE if task.startswith("balance") else PELVIS_STAND
    parts: list[Sequence[float]] = [pelvis, IDENTITY_QUAT, STAND_JOINTS]
    if task == "sit_hard":
        parts += [CHAIR_POS, IDENTITY_QUAT]
    if task.startswith("balance"):
        parts += [(0.0, 0.0, BOARD_Z), IDENTITY_QUAT]
    if task == "balance_hard":
        parts += [(0.0, 0.0, PIVOT_RADIUS), IDENTITY_QUAT]
    return np.concatenate([np.asarray(p, dtype=np.float64) for p in parts])


def build_spec(task: str, h1_model: str = DEFAULT_H1_MODEL, ankle_mesh: str | None = None) -> mujoco.MjSpec:
    """The full MjSpec of a task: H1, world, task props, physics options and the ``home`` keyframe.

    ``h1_model='humanoidbench'`` also gives the props HumanoidBench's compiled inertials (`HB_PROP_INERTIALS`).
    """
    check_task(task)
    spec = h1_spec(h1_model, ankle_mesh)
    spec.modelname = f"h1_{task}"
    set_physics_options(spec)
    add_world(spec)
    if task == "stair":
        add_stairs(spec)
    elif task == "slide":
        add_slides(spec)
    elif task.startswith("sit"):
        add_chair(spec, free=task == "sit_hard")
    elif task.startswith("balance"):
        add_balance(spec, free_pivot=task == "balance_hard")
    elif task == "pole":
        add_poles(spec)
    if h1_model == "humanoidbench":
        set_humanoidbench_inertials(spec)
    spec.add_key(name="home", qpos=keyframe_qpos(task).tolist())
    return spec


def set_humanoidbench_inertials(spec: mujoco.MjSpec) -> None:
    """The props' inertials as HumanoidBench's compiled model has them (spec section 3b), where present."""
    for name, (mass, ipos, iquat, inertia) in HB_PROP_INERTIALS.items():
        body = spec.body(name)
        if body is not None:
            body.explicitinertial = True
            body.mass, body.ipos, body.iquat, body.inertia = mass, ipos, iquat, inertia


@cache
def _compiled(task: str, h1_model: str, ankle_mesh: str | None) -> mujoco.MjModel:
    return build_spec(task, h1_model, ankle_mesh).compile()


def build_model(task: str, h1_model: str = DEFAULT_H1_MODEL, ankle_mesh: str | None = None) -> mujoco.MjModel:
    """A compiled MjModel of the task (compiled once per process, task, model and mesh file, then copied:
    meshes are slow). ``ankle_mesh``: an explicit ankle STL path, else resolved by `core.assets`."""
    import copy

    mesh = ankle_mesh_path(h1_model, ankle_mesh)  # resolved (and checked) first: the cache keys on the file
    return copy.deepcopy(_compiled(task, h1_model, None if mesh is None else str(mesh)))
