"""Choose MuJoCo's offscreen GL backend before mujoco is imported: EGL with a GPU, else OSMesa.

MuJoCo reads ``MUJOCO_GL`` once, when ``mujoco`` is first imported, so this runs at package import.
Override with ``MVR_HARNESS_GL=egl|osmesa|glfw`` (or set ``MUJOCO_GL`` yourself, which always wins).
"""

from __future__ import annotations

import ctypes.util
import os
from pathlib import Path

VALID_BACKENDS = ("egl", "osmesa", "glfw")


def has_nvidia_gpu() -> bool:
    """True when an NVIDIA device node exists (the case where EGL renders on the GPU)."""
    return Path("/dev/nvidia0").exists() or Path("/dev/nvidiactl").exists()


def detect_backend() -> str:
    """The backend that will render offscreen here: the override, else EGL on GPUs, else OSMesa."""
    override = os.environ.get("MVR_HARNESS_GL", "").strip().lower()
    if override:
        if override not in VALID_BACKENDS:
            raise ValueError(f"MVR_HARNESS_GL={override!r} is not a GL backend; valid: {', '.join(VALID_BACKENDS)}")
        return override
    if has_nvidia_gpu():
        return "egl"
    if ctypes.util.find_library("OSMesa"):
        return "osmesa"
    return "egl"  # EGL on Mesa (llvmpipe) also renders on the CPU


def configure_gl() -> str:
    """Set ``MUJOCO_GL`` (and PyOpenGL's platform) unless the user already did; return the backend."""
    backend = os.environ.get("MUJOCO_GL") or detect_backend()
    os.environ["MUJOCO_GL"] = backend
    if backend in ("egl", "osmesa"):
        os.environ.setdefault("PYOPENGL_PLATFORM", backend)
    return backend
