"""The humanoid suite's camera rig: four COM-tracking azimuth views for MVR plus HumanoidBench's view."""

from __future__ import annotations

import math

from core.rendering import CameraRig, CameraSpec, azimuth_views

MVR_AZIMUTHS = (0, 90, 180, 270)  # the robot faces +x, so az180 looks at its front
MVR_DISTANCE, MVR_ELEVATION = 4.0, -15.0  # m, degrees
TRACK_BODY = "pelvis"  # the pelvis subtree COM is the whole robot's COM

# HumanoidBench's cam_default: a trackcom camera offset (1.98, 3.0, 0.84) m from the COM, looking along
# azimuth -116.6° (xyaxes x-axis (-2, 1, 0)), elevation -15°, fovy 45°.
CAM_DEFAULT_OFFSET = (1.98, 3.0, 0.84)
CAM_DEFAULT_AZIMUTH = math.degrees(math.atan2(-2.0, -1.0))  # -116.57°
CAM_DEFAULT_ELEVATION = -15.0


def cam_default_view() -> CameraSpec:
    """A free COM-tracking camera with cam_default's position and orientation.

    A free camera sits at ``lookat - distance * forward``; we take the lookat on the viewing ray closest
    to the COM, so the camera lands exactly at COM + offset and points the same way.
    """
    az, el = math.radians(CAM_DEFAULT_AZIMUTH), math.radians(CAM_DEFAULT_ELEVATION)
    forward = (math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el))
    distance = -sum(o * f for o, f in zip(CAM_DEFAULT_OFFSET, forward, strict=True))
    lookat = tuple(o + distance * f for o, f in zip(CAM_DEFAULT_OFFSET, forward, strict=True))
    return CameraSpec(name="cam_default", azimuth=CAM_DEFAULT_AZIMUTH, elevation=CAM_DEFAULT_ELEVATION,
                      distance=distance, lookat=(lookat[0], lookat[1], lookat[2]), track_body=TRACK_BODY)


def humanoid_rig() -> CameraRig:
    """az000/az090/az180/az270 around the robot's COM (4 m, -15°) for MVR, plus ``cam_default`` (also the default
    view of pixel observations, ``obs.visual``)."""
    views = azimuth_views(MVR_AZIMUTHS, distance=MVR_DISTANCE, elevation=MVR_ELEVATION, lookat=(0.0, 0.0, 0.0),
                          track_body=TRACK_BODY)
    return CameraRig(views=(*views, cam_default_view()), default_views=tuple(v.name for v in views),
                     extra={"video": "cam_default", "obs": "cam_default"})
