"""The probes of `harness doctor`: each fills its part of `Facts` from this machine (cores, GPUs, JAX, torch, a GL
test render in a child process, where weights and assets resolve, installed versions against pyproject.toml)."""

from __future__ import annotations

import json
import os
import platform
import re
import shutil
import subprocess
import sys
from importlib import metadata
from pathlib import Path
from typing import Any

from harness.doctor.facts import RENDER_SIZE, Facts, Located, VersionFact

ROOT = Path(__file__).resolve().parents[2]
"""The checkout (or installed package root) holding core/ and pyproject.toml."""
VERSIONED = ("sbx-rl", "stable-baselines3", "sb3-contrib", "jax", "jaxlib", "flax", "optax", "torch", "mujoco",
             "metaworld", "gymnasium", "dm-control", "numpy")
"""The libraries whose versions doctor shows beside their pyproject.toml requirement."""
JAX_CUDA_PLUGINS = ("jax-cuda12-plugin", "jax-cuda13-plugin")


def short_error(err: BaseException) -> str:
    """``Type: message`` on one line, the message cut to 300 characters."""
    text = " ".join(str(err).split())
    return f"{type(err).__name__}: {text[:300]}" if text else type(err).__name__


def _dist_version(name: str) -> str | None:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def probe_machine(facts: Facts) -> None:
    """Python, the system, cores and CPU affinity, the NVIDIA device node and the GPUs ``nvidia-smi`` lists."""
    facts.python = platform.python_version()
    facts.system = f"{platform.system()} {platform.release()} {platform.machine()}"
    facts.cpus = os.cpu_count() or 0
    facts.affinity = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    from core.gl import has_nvidia_gpu

    facts.nvidia_device = has_nvidia_gpu()
    smi = shutil.which("nvidia-smi")
    if smi:
        try:
            out = subprocess.run([smi, "--query-gpu=name,memory.total,driver_version", "--format=csv,noheader"],
                                 capture_output=True, text=True, timeout=20)
            if out.returncode == 0:
                facts.gpus = [" ".join(line.split()) for line in out.stdout.splitlines() if line.strip()]
        except (OSError, subprocess.SubprocessError):
            pass


def probe_jax(facts: Facts) -> None:
    """JAX's version, backend and devices, its CUDA plugin and the variables that steer it, or why it cannot start."""
    j = facts.jax
    j.platforms_env, j.xla_flags = os.environ.get("JAX_PLATFORMS"), os.environ.get("XLA_FLAGS")
    j.jaxlib = _dist_version("jaxlib")
    j.cuda_plugin = next((f"{p} {_dist_version(p)}" for p in JAX_CUDA_PLUGINS if _dist_version(p)), None)
    try:
        import jax

        j.version = jax.__version__
        j.backend = jax.default_backend()
        j.devices = [f"{d.platform}:{d.id} {getattr(d, 'device_kind', '')}".strip() for d in jax.devices()]
    except Exception as err:  # no jaxlib, or a backend that cannot start (JAX_PLATFORMS=cuda without a GPU)
        j.error = short_error(err) if str(err).strip() else f"no backend could be initialised ({type(err).__name__})"


def probe_torch(facts: Facts) -> None:
    """torch's version, CUDA build and devices, cuDNN and threads, or why it cannot be imported."""
    t = facts.torch
    try:
        import torch

        t.version = torch.__version__
        t.cuda_build = torch.version.cuda
        t.cuda_available = bool(torch.cuda.is_available())
        if t.cuda_available:
            t.devices = [torch.cuda.get_device_name(i) for i in range(torch.cuda.device_count())]
        cudnn = torch.backends.cudnn.version() if torch.backends.cudnn.is_available() else None
        t.cudnn = None if cudnn is None else str(cudnn)
        t.threads = torch.get_num_threads()
    except Exception as err:
        t.error = short_error(err)


_RENDER_SCRIPT = """
import json, sys, time
import core  # MUJOCO_GL as the harness chooses it, before mujoco
import mujoco
xml = '''<mujoco><worldbody><light pos="0 0 3"/><geom type="plane" size="2 2 .1"/>
<geom type="box" size=".2 .2 .2" pos="0 0 .3" rgba=".8 .3 .2 1"/>
<camera name="c" pos="0 -2 1" xyaxes="1 0 0 0 .45 .9"/></worldbody></mujoco>'''
m = mujoco.MjModel.from_xml_string(xml)
d = mujoco.MjData(m)
mujoco.mj_forward(m, d)
size = int(sys.argv[1])
t0 = time.perf_counter()
r = mujoco.Renderer(m, size, size)
r.update_scene(d, camera="c")
frame = r.render()
first = time.perf_counter() - t0
n = 20
t0 = time.perf_counter()
for _ in range(n):
    r.update_scene(d, camera="c")
    frame = r.render()
per = (time.perf_counter() - t0) / n
assert frame.shape == (size, size, 3) and frame.std() > 0, "the test render is blank"
print(json.dumps({"first_ms": 1e3 * first, "ms_per_frame": 1e3 * per}))
"""


def gl_reason(backend: str) -> str:
    """Why ``backend`` is the one (core.gl's choice, or the user's MUJOCO_GL)."""
    from core.gl import detect_backend, has_nvidia_gpu

    override = os.environ.get("MVR_HARNESS_GL", "").strip().lower()
    try:
        auto = detect_backend()
    except ValueError:
        auto = ""
    if backend != auto:
        return "MUJOCO_GL set before the harness chose"
    if override:
        return "MVR_HARNESS_GL"
    if has_nvidia_gpu():
        return "auto: NVIDIA device"
    return "auto: libOSMesa found, no NVIDIA device" if backend == "osmesa" else "auto: no libOSMesa, EGL (Mesa)"


def probe_gl(facts: Facts, size: int = RENDER_SIZE) -> None:
    """A test render in a child process (a broken GL stack may take its process down with it)."""
    g = facts.gl
    g.backend, g.size = os.environ.get("MUJOCO_GL", ""), size
    g.reason = gl_reason(g.backend)
    root = str(ROOT)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [root, os.environ.get("PYTHONPATH")]))}
    try:
        out = subprocess.run([sys.executable, "-c", _RENDER_SCRIPT, str(size)], capture_output=True, text=True,
                             timeout=120, env=env)
    except (OSError, subprocess.SubprocessError) as err:
        g.error = short_error(err)
        return
    if out.returncode != 0:
        lines = [ln for ln in (out.stderr or out.stdout).strip().splitlines() if ln.strip()]
        g.error = lines[-1][:300] if lines else f"the test render exited with status {out.returncode}"
        return
    data = json.loads(out.stdout.strip().splitlines()[-1])
    g.first_ms, g.ms_per_frame = float(data["first_ms"]), float(data["ms_per_frame"])


def _weight_where(path: Path, spec: Any) -> str:
    """Where a resolved weights file came from: its environment variable, the cache, or bundled."""
    from vlm.backbones.weights import weights_dir

    if os.environ.get(spec.env_var) and Path(os.environ[spec.env_var]).expanduser() == path:
        return f"${spec.env_var}"
    try:
        path.resolve().relative_to(weights_dir().resolve())
        return "cache"
    except ValueError:
        return "bundled"


def probe_weights(facts: Facts) -> None:
    """Each backbone's weights (viclip-l: either official file), the S3D dictionary and the ViCLIP tokenizer's
    vocabulary: where each resolves, or its fetch command."""
    from core.fetch import MissingFileError
    from vlm.backbones import BACKBONES
    from vlm.backbones.weights import (
        BACKBONE_WEIGHTS,
        KNOWN_WEIGHTS,
        resolve_backbone_weights,
        weight_spec,
    )

    names = [b for b in BACKBONES.names() if BACKBONE_WEIGHTS.get(b, (b,))[0] in KNOWN_WEIGHTS]
    names += [n for n in ("s3d-howto100m-dict", "clip-bpe-vocab") if n in KNOWN_WEIGHTS]
    for name in names:
        files = BACKBONE_WEIGHTS.get(name, (name,))
        try:
            path = resolve_backbone_weights(name)
            spec = next((weight_spec(n) for n in files if weight_spec(n).filename == path.name), weight_spec(files[0]))
            facts.weights.append(Located(name, _weight_where(path, spec), str(path)))
        except Exception as err:  # missing, a variable pointing nowhere, a file that fails its check
            missing = isinstance(err, MissingFileError) and not err.points_nowhere
            facts.weights.append(Located(name, problem="missing" if missing else short_error(err),
                                         fix=weight_spec(files[0]).fetch_command))


def probe_assets(facts: Facts) -> None:
    """Where each registered data asset resolves (its sha256 checked), or its problem and fetch command."""
    from core.assets import ASSETS, AssetError, locate_asset

    for name, spec in sorted(ASSETS.items()):
        try:
            where, path = locate_asset(name)
            facts.assets.append(Located(name, where, str(path), shipped=spec.shipped))
        except AssetError as err:
            facts.assets.append(Located(name, problem=str(err), fix=spec.fetch_command, shipped=spec.shipped))


def requirements() -> dict[str, str]:
    """Distribution -> version specifier of the project's dependencies: the checkout's pyproject.toml (what an
    editable install follows), else the installed package's metadata."""
    from packaging.requirements import Requirement

    pyproject = ROOT / "pyproject.toml"
    if pyproject.is_file():
        import tomllib

        lines = tomllib.loads(pyproject.read_text())["project"]["dependencies"]
    else:
        lines = [r for r in (metadata.requires("mvr-harness") or []) if "extra ==" not in r]
    out = {}
    for line in lines:
        req = Requirement(line)
        lower_first = sorted(req.specifier, key=lambda sp: (sp.operator not in (">=", ">", "==", "~="), str(sp)))
        out[re.sub(r"[-_.]+", "-", req.name).lower()] = ",".join(str(sp) for sp in lower_first)
    return out


def probe_versions(facts: Facts) -> None:
    """The installed version of each of `VERSIONED` beside its requirement."""
    reqs = requirements()
    for dist in VERSIONED:
        facts.versions.append(VersionFact(dist, _dist_version(dist), reqs.get(dist, "")))
