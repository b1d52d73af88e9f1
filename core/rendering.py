"""Camera rigs, offscreen rendering from recorded physics states and scenes, and the visual quality presets.

Rendering never steps or changes a training env: a `SceneRenderer` owns its own copy of the `MjModel` and its
own `MjData`, applies an episode's scene (`capture_scene`: what the task's reset wrote into the model, e.g.
MetaWorld's object and goal placements), loads a recorded physics state (`capture_state`), runs kinematics
and draws from any camera of a task's rig.
"""

from __future__ import annotations

import copy
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal

import mujoco  # core/__init__ has chosen MUJOCO_GL before this first import
import numpy as np

from core.registry import UnknownNameError


class UnknownViewError(UnknownNameError):
    """A camera view the rig does not have (a KeyError, as before; the CLI prints it as one line)."""

    def __init__(self, name: str, choices: list[str]) -> None:
        super().__init__("view", name, choices)
        self.args = (f"unknown view {name!r}; this rig has: {', '.join(choices)}",)


# Everything mj_setState needs to reproduce a frame: positions, velocities, actuator and mocap state.
STATE_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION

SCENE_FIELDS = (
    "body_pos", "body_quat", "body_ipos", "body_iquat", "body_mass",
    "geom_pos", "geom_quat", "geom_size", "geom_rgba",
    "site_pos", "site_quat", "site_size", "site_rgba",
    "cam_pos", "cam_quat", "cam_fovy", "light_pos", "light_dir", "mat_rgba",
)
"""Every model field that changes a picture and that a task's reset may write (MetaWorld writes ``body_pos`` and
``site_pos``). Generic on purpose: no suite declares anything, a new suite is covered, and the whole set is
~1-2k numbers an episode (a few % of its physics states). `tests/runtime/test_scene.py` checks, for every shipped task,
that resets write no model field outside this set. Body masses and inertial frames move ``subtree_com``, which
tracking cameras look at."""

Scene = dict[str, np.ndarray]
"""An episode's scene: `SCENE_FIELDS` name -> a copy of that model array as the episode's reset left it."""

VISUAL_PRESETS = ("fast", "default")
"""`fast`: no shadows, reflections or multisampling (about 10x faster on CPU); `default`: MuJoCo's."""


@dataclass(frozen=True)
class CameraSpec:
    """One viewpoint: a free camera around a (possibly tracked) point, or a named model camera."""

    name: str
    """The view's name in the rig, e.g. ``az090`` or ``corner2``."""
    kind: Literal["free", "fixed"] = "free"
    """``free``: lookat/distance/azimuth/elevation; ``fixed``: the model camera ``camera``."""
    azimuth: float = 0.0
    """Degrees, MuJoCo convention (0 looks along +x... from -x; 180 looks back along -x)."""
    elevation: float = -20.0
    """Degrees; negative looks down."""
    distance: float = 2.0
    """Metres from the lookat point."""
    lookat: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """World point the free camera looks at (offset from the tracked point when ``track_body`` is set)."""
    track_body: str | None = None
    """If set, the lookat follows this body's subtree centre of mass (e.g. the humanoid's pelvis)."""
    camera: str | None = None
    """Model camera name for ``kind="fixed"``."""
    rotate_180: bool = False
    """Rotate the image by 180 degrees (MetaWorld's corner cameras are mounted upside down)."""

    def __post_init__(self) -> None:
        if self.kind not in ("free", "fixed"):
            raise ValueError(f"camera {self.name!r}: kind must be 'free' or 'fixed', got {self.kind!r}")
        if self.kind == "fixed" and not self.camera:
            raise ValueError(f"camera {self.name!r}: a fixed camera needs the model camera's name")


@dataclass(frozen=True)
class CameraRig:
    """The viewpoints of a task: the four azimuth views MVR samples from, plus extra named views."""

    views: tuple[CameraSpec, ...]
    default_views: tuple[str, ...] = ()
    """The views MVR draws from (the four azimuths); empty means all views."""
    extra: dict[str, str] = field(default_factory=dict)
    """Role -> view name, e.g. ``{"hand": "gripperPOV"}`` for the hand-camera ablation, ``{"obs": "corner2"}`` for
    pixel observations."""

    def names(self) -> list[str]:
        return [v.name for v in self.views]

    def get(self, name: str) -> CameraSpec:
        for v in self.views:
            if v.name == name:
                return v
        raise UnknownViewError(name, self.names())

    def mvr_views(self) -> list[str]:
        return list(self.default_views) or self.names()

    def observation_view(self) -> str:
        """The default view of pixel observations: the ``obs`` role, else the first view."""
        return self.extra.get("obs") or self.names()[0]


def azimuth_views(
    azimuths: Iterable[float], *, distance: float, elevation: float, lookat: Sequence[float],
    track_body: str | None = None, prefix: str = "az",
) -> tuple[CameraSpec, ...]:
    """Free cameras at the given azimuths around one (tracked) point, named ``az000``, ``az090``..."""
    return tuple(
        CameraSpec(
            name=f"{prefix}{int(a) % 360:03d}", azimuth=float(a), elevation=elevation, distance=distance,
            lookat=(float(lookat[0]), float(lookat[1]), float(lookat[2])), track_body=track_body,
        )
        for a in azimuths
    )


def capture_state(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """The physics state needed to re-render this instant (float64 vector, `STATE_SPEC`)."""
    out = np.empty(mujoco.mj_stateSize(model, STATE_SPEC))
    mujoco.mj_getState(model, data, out, STATE_SPEC)
    return out


def capture_scene(model: mujoco.MjModel) -> Scene:
    """The model's current scene (copies of every `SCENE_FIELDS` array): taken right after a reset."""
    return {name: np.array(getattr(model, name), copy=True) for name in SCENE_FIELDS}


def scene_to_json(scene: Mapping[str, np.ndarray]) -> dict[str, list]:
    """A scene as JSON lists (exact: float64 and float32 values survive a JSON round trip)."""
    return {name: np.asarray(v).tolist() for name, v in scene.items()}


def scene_from_json(data: Mapping[str, list]) -> Scene:
    """`scene_to_json`'s inverse (dtypes are restored when the scene is applied to a model)."""
    return {str(name): np.asarray(v, dtype=np.float64) for name, v in data.items()}


def apply_scene(model: mujoco.MjModel, scene: Mapping[str, np.ndarray]) -> None:
    """Write ``scene`` into ``model`` (a renderer's own copy, never a live env's); shapes must match."""
    for name, values in scene.items():
        if name not in SCENE_FIELDS:
            raise ValueError(f"scene field {name!r} is not a scene field; valid: {', '.join(SCENE_FIELDS)}")
        target = getattr(model, name)
        values = np.asarray(values)
        if values.size == 0 == target.size:  # an empty table comes back from JSON as []
            continue
        if values.shape != target.shape:
            raise ValueError(f"scene field {name!r} has shape {values.shape}, this model's is {target.shape}: "
                             "the scene was recorded on another model")
        target[...] = values


class SceneRenderer:
    """Offscreen renderer over its own copy of the model and its own MjData: set a scene and a recorded state,
    draw any rig view. The model passed in is copied, never written."""

    def __init__(self, model: mujoco.MjModel, rig: CameraRig, width: int = 224, height: int = 224,
                 visual: str = "fast") -> None:
        if visual not in VISUAL_PRESETS:
            raise ValueError(f"visual preset {visual!r} unknown; valid: {', '.join(VISUAL_PRESETS)}")
        self.source_model = model
        model = copy.copy(model)  # MjModel's copy is deep: scenes and visual settings stay out of the live env
        self.model, self.rig, self.visual = model, rig, visual
        self.base_scene = capture_scene(model)
        self.data = mujoco.MjData(model)
        if visual == "fast":
            model.vis.quality.offsamples = 0
        # The offscreen buffer must hold the image; models ship 640x480 by default.
        model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), width)
        model.vis.global_.offheight = max(int(model.vis.global_.offheight), height)
        self._renderer = mujoco.Renderer(model, height=height, width=width)
        self._cams: dict[str, mujoco.MjvCamera | int] = {}
        for spec in rig.views:
            self._cams[spec.name] = self._make_camera(spec)

    def _make_camera(self, spec: CameraSpec) -> mujoco.MjvCamera | int:
        if spec.kind == "fixed":
            cam_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, spec.camera)
            if cam_id < 0:
                raise KeyError(f"view {spec.name!r}: the model has no camera named {spec.camera!r}")
            return cam_id
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.azimuth, cam.elevation, cam.distance = spec.azimuth, spec.elevation, spec.distance
        cam.lookat[:] = spec.lookat
        if spec.track_body is not None:
            body = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, spec.track_body)
            if body < 0:
                raise KeyError(f"view {spec.name!r}: the model has no body named {spec.track_body!r}")
            self._track = getattr(self, "_track", {})
            self._track[spec.name] = body
        return cam

    def set_scene(self, scene: Mapping[str, np.ndarray] | None) -> None:
        """Draw the following states in ``scene`` (`capture_scene` of their episode); None: the scene of the model
        this renderer was made from."""
        apply_scene(self.model, self.base_scene if scene is None else scene)

    def set_state(self, state: np.ndarray) -> None:
        """Load a recorded state (from `capture_state`) and recompute positions for drawing."""
        mujoco.mj_setState(self.model, self.data, np.asarray(state, dtype=np.float64), STATE_SPEC)
        mujoco.mj_forward(self.model, self.data)

    def render(self, view: str, data: mujoco.MjData | None = None) -> np.ndarray:
        """Draw ``view`` of ``data`` (default: this renderer's own data) as uint8[H, W, 3], upright."""
        data = self.data if data is None else data
        spec = self.rig.get(view)
        cam = self._cams[spec.name]
        if isinstance(cam, mujoco.MjvCamera) and spec.track_body is not None:
            cam.lookat[:] = data.subtree_com[self._track[spec.name]] + np.asarray(spec.lookat)
        self._renderer.update_scene(data, camera=cam)
        if self.visual == "fast":
            self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
            self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        img = self._renderer.render()
        return np.ascontiguousarray(img[::-1, ::-1]) if spec.rotate_180 else img

    def render_states(self, states: np.ndarray, view: str, scene: Mapping[str, np.ndarray] | None = None,
                      ) -> np.ndarray:
        """Render a sequence of recorded states of one episode (its ``scene``) from one view: uint8[T, H, W, 3]."""
        self.set_scene(scene)
        frames = []
        for s in states:
            self.set_state(s)
            frames.append(self.render(view))
        return np.stack(frames) if frames else np.zeros((0, self._renderer.height, self._renderer.width, 3), np.uint8)

    def close(self) -> None:
        """Free GL resources without corrupting other live renderers of this process.

        ``mujoco.Renderer.close`` destroys its GL context first and then frees the MjrContext's GL objects
        on whichever context is current (another renderer's: garbage frames afterwards, seen with OSMesa);
        so free the MjrContext with its own context current first.
        """
        inner = self._renderer
        gl_context, mjr_context = getattr(inner, "_gl_context", None), getattr(inner, "_mjr_context", None)
        if gl_context is not None and mjr_context is not None:
            gl_context.make_current()
            mjr_context.free()
            inner._mjr_context = None
        inner.close()

    def __enter__(self) -> SceneRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
