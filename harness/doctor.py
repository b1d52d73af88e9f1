"""``harness doctor``: one screen of what a run on this machine would use, and what is missing.

It probes (`collect`) the JAX backend and devices the agent trains on, torch's device and CUDA/cuDNN versions for
the VLM, the offscreen GL backend with a test render, cores and CPU affinity, where VLM weights and data assets
resolve from, and the versions of the libraries pyproject.toml pins; it builds a tiny SBX agent and the default
suites' envs, and checks `runtime.agents.LIBRARY_INTERNALS` on the agent. `findings` turns the facts into one
warning line per mismatch (a CUDA torch beside a CPU jaxlib, no GL, a version outside its pin, ...) and an error
line for each thing that stops a default run; the exit status is 1 when there is an error, else 0.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any, Literal

VERSIONED = ("sbx-rl", "stable-baselines3", "sb3-contrib", "jax", "jaxlib", "flax", "optax", "torch", "mujoco",
             "metaworld", "gymnasium", "dm-control", "numpy")
"""The libraries whose versions doctor shows beside their pyproject.toml requirement."""
CONTRACT_PINNED = ("sbx-rl", "stable-baselines3", "sb3-contrib")
"""Pinned because runtime/agents/ relies on their internals (tests/test_sb3_contract.py)."""
JAX_CUDA_PLUGINS = ("jax-cuda12-plugin", "jax-cuda13-plugin")
RENDER_SIZE = 224
FIX_CUDA = "make install ACCEL=cuda"


# ---------------------------------------------------------------------------------------------------- facts


@dataclass
class JaxFacts:
    """The JAX the agent (SBX) trains with."""

    version: str | None = None
    jaxlib: str | None = None
    backend: str | None = None
    devices: list[str] = field(default_factory=list)
    cuda_plugin: str | None = None
    """The installed jax CUDA plugin (``jax-cuda12-plugin 0.10.2``), None for a CPU-only jaxlib."""
    platforms_env: str | None = None
    xla_flags: str | None = None
    error: str | None = None


@dataclass
class TorchFacts:
    """The torch the VLM backbones and reward-model fits use."""

    version: str | None = None
    cuda_build: str | None = None
    """CUDA version torch was built for (``torch.version.cuda``), None for a CPU build."""
    cuda_available: bool = False
    devices: list[str] = field(default_factory=list)
    cudnn: str | None = None
    threads: int | None = None
    error: str | None = None


@dataclass
class GlFacts:
    """MuJoCo's offscreen GL backend and a test render's time."""

    backend: str = ""
    reason: str = ""
    size: int = RENDER_SIZE
    first_ms: float | None = None
    ms_per_frame: float | None = None
    error: str | None = None


@dataclass
class Located:
    """Where one weight file or asset resolves (``where``: a variable, the cache, package data), or its problem."""

    name: str
    where: str | None = None
    path: str | None = None
    problem: str | None = None
    fix: str = ""
    shipped: bool = False


@dataclass
class VersionFact:
    """An installed distribution's version against the project's requirement."""

    dist: str
    installed: str | None
    required: str

    @property
    def ok(self) -> bool:
        if self.installed is None:
            return False
        if not self.required:
            return True
        from packaging.specifiers import SpecifierSet

        return SpecifierSet(self.required).contains(self.installed, prereleases=True)


@dataclass
class Probe:
    """One thing built to see that a default run can start (an agent, an env), its time or its error."""

    what: str
    seconds: float | None = None
    error: str | None = None


@dataclass
class Facts:
    """Everything `collect` found; `findings` and `render` read only this (tests build it by hand)."""

    python: str = ""
    system: str = ""
    cpus: int = 0
    affinity: list[int] = field(default_factory=list)
    gpus: list[str] = field(default_factory=list)
    """GPUs the NVIDIA driver lists (``nvidia-smi``), empty without a working driver."""
    nvidia_device: bool = False
    """An NVIDIA device node exists (``/dev/nvidia*``)."""
    jax: JaxFacts = field(default_factory=JaxFacts)
    torch: TorchFacts = field(default_factory=TorchFacts)
    gl: GlFacts = field(default_factory=GlFacts)
    weights: list[Located] = field(default_factory=list)
    assets: list[Located] = field(default_factory=list)
    versions: list[VersionFact] = field(default_factory=list)
    probes: list[Probe] = field(default_factory=list)
    internals_checked: int = 0
    internals_missing: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class Finding:
    """A warning (the run starts, but not as one would expect) or an error (a default run could not start)."""

    level: Literal["warning", "error"]
    text: str


def _short(err: BaseException) -> str:
    text = " ".join(str(err).split())
    return f"{type(err).__name__}: {text[:300]}" if text else type(err).__name__


def _dist_version(name: str) -> str | None:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def probe_machine(facts: Facts) -> None:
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
        j.error = _short(err) if str(err).strip() else f"no backend could be initialised ({type(err).__name__})"


def probe_torch(facts: Facts) -> None:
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
        t.error = _short(err)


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
    root = str(Path(__file__).resolve().parents[1])
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [root, os.environ.get("PYTHONPATH")]))}
    try:
        out = subprocess.run([sys.executable, "-c", _RENDER_SCRIPT, str(size)], capture_output=True, text=True,
                             timeout=120, env=env)
    except (OSError, subprocess.SubprocessError) as err:
        g.error = _short(err)
        return
    if out.returncode != 0:
        lines = [ln for ln in (out.stderr or out.stdout).strip().splitlines() if ln.strip()]
        g.error = lines[-1][:300] if lines else f"the test render exited with status {out.returncode}"
        return
    data = json.loads(out.stdout.strip().splitlines()[-1])
    g.first_ms, g.ms_per_frame = float(data["first_ms"]), float(data["ms_per_frame"])


def _weight_where(path: Path, spec: Any) -> str:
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
            missing = type(err).__name__ == "MissingWeightsError" and "(not set)" in str(err)
            facts.weights.append(Located(name, problem="missing" if missing else _short(err),
                                         fix=weight_spec(files[0]).fetch_command))


def probe_assets(facts: Facts) -> None:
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

    pyproject = Path(__file__).resolve().parents[1] / "pyproject.toml"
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
    reqs = requirements()
    for dist in VERSIONED:
        facts.versions.append(VersionFact(dist, _dist_version(dist), reqs.get(dist, "")))


def _timed(facts: Facts, what: str, fn: Callable[[], Any]) -> Any:
    t0 = time.perf_counter()
    try:
        out = fn()
    except Exception as err:
        facts.probes.append(Probe(what, error=_short(err)))
        return None
    facts.probes.append(Probe(what, seconds=time.perf_counter() - t0))
    return out


def _tiny_agent() -> Any:
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv

    from runtime.agents import build_agent
    from runtime.config import resolve_config

    cfg = resolve_config({"agent.net_arch": "8", "agent.buffer_size": 256, "agent.batch_size": 8,
                          "env.n_envs": 2}).agent
    env = DummyVecEnv([lambda: gym.make("Pendulum-v1") for _ in range(2)])
    model = build_agent(cfg, env, seed=0, total_steps=1000, n_envs=2)
    model.learn(total_timesteps=16)  # the loop's warm-up: sets the internals the harness reads
    return model


def check_internals(objects: list[Any]) -> tuple[int, list[str]]:
    """(entries checked, ``Class.name`` missing) of `LIBRARY_INTERNALS` on ``objects`` (an agent and its parts);
    entries no object is an instance of are left to tests/test_sb3_contract.py."""
    from runtime.agents import LIBRARY_INTERNALS

    checked, missing = 0, []
    for entry in LIBRARY_INTERNALS:
        try:
            cls = entry.owner_class()
        except (ImportError, AttributeError):
            missing.append(f"{entry.owner} (gone)")
            continue
        carriers = [o for o in objects if isinstance(o, cls)]
        if carriers:
            checked += 1
            missing += sorted({m for o in carriers for m in entry.missing(o)})
    return checked, missing


def probe_runs(facts: Facts) -> None:
    """Build what a default run builds first: the SBX agent (on JAX's default device) and the suites' envs."""
    if facts.jax.error is None:
        model = _timed(facts, "SBX TQC agent", _tiny_agent)
        if model is not None:
            facts.internals_checked, facts.internals_missing = check_internals(
                [model, model.policy, model.replay_buffer])

    def env(suite: str, task: str) -> Callable[[], None]:
        def build() -> None:
            import tasks
            from runtime.config import EnvConfig

            e = tasks.get_task(suite, task).configured(EnvConfig()).make_env(0)
            e.reset(seed=0)
            e.close()

        return build

    _timed(facts, "env cw10/window-close", env("cw10", "window-close"))
    _timed(facts, "env humanoid/stand", env("humanoid", "stand"))


def collect(render_size: int = RENDER_SIZE) -> Facts:
    """Probe this machine (a few seconds: imports, a tiny agent, two envs and a test render)."""
    import core  # noqa: F401  (MUJOCO_GL before anything imports mujoco)

    facts = Facts()
    probe_machine(facts)
    probe_jax(facts)
    probe_torch(facts)
    probe_gl(facts, render_size)
    probe_weights(facts)
    probe_assets(facts)
    probe_versions(facts)
    probe_runs(facts)
    return facts


# ------------------------------------------------------------------------------------------------ findings


def findings(f: Facts) -> list[Finding]:
    """A warning line per mismatch and an error line per thing that stops a default run (pure: reads ``f``)."""
    out: list[Finding] = []

    def warn(text: str) -> None:
        out.append(Finding("warning", text))

    def error(text: str) -> None:
        out.append(Finding("error", text))

    gpu = bool(f.gpus) or f.nvidia_device
    j, t = f.jax, f.torch
    jax_gpu = j.backend in ("gpu", "cuda", "rocm")
    if j.error:
        error(f"JAX cannot start ({j.error}): the agent cannot train"
              + (f"; JAX_PLATFORMS={j.platforms_env}" if j.platforms_env else ""))
    elif gpu and not jax_gpu:
        if j.platforms_env and "cpu" in j.platforms_env.split(",") and "cuda" not in j.platforms_env:
            warn(f"an NVIDIA GPU is present but JAX_PLATFORMS={j.platforms_env}: the agent (SBX/JAX) trains on the CPU")
        elif j.cuda_plugin:
            warn(f"{j.cuda_plugin} is installed but JAX runs on {j.backend}: the agent trains on the CPU (driver or "
                 "CUDA mismatch? python -c 'import jax; jax.devices(\"cuda\")' says why)")
        else:
            warn(f"an NVIDIA GPU is present but jaxlib is CPU-only: the agent (SBX/JAX) trains on the CPU; {FIX_CUDA}")
    if t.error:
        error(f"torch cannot be imported ({t.error})")
    else:
        if t.cuda_available and not jax_gpu and not j.error:
            warn("CUDA torch with a CPU jaxlib: the VLM runs on the GPU while the agent trains on the CPU; "
                 + (FIX_CUDA if not j.cuda_plugin else "see the JAX warning"))
        if jax_gpu and not t.cuda_available:
            warn("JAX uses the GPU but torch does not: the VLM encodes on the CPU; " + FIX_CUDA)
        if gpu and t.cuda_build is None:
            warn(f"an NVIDIA GPU is present but torch {t.version} is a CPU build: the VLM encodes on the CPU; "
                 f"{FIX_CUDA}")
        elif gpu and not t.cuda_available:
            warn(f"torch is built for CUDA {t.cuda_build} but sees no GPU (driver older than the build?)")
    if f.gl.error:
        warn(f"no working offscreen GL ({f.gl.backend or 'none'}: {f.gl.error}): methods that film episodes cannot "
             "run; CPU: apt-get install libosmesa6 (scripts/install-gl.sh), GPU: the NVIDIA driver's EGL")
    elif gpu and f.gl.backend == "osmesa":
        warn("rendering on the CPU (OSMesa) although an NVIDIA GPU is present: set MVR_HARNESS_GL=egl")
    missing_weights = [w.name for w in f.weights if w.problem == "missing"]
    if missing_weights:
        warn(f"no weights for {', '.join(missing_weights)}: VLM methods using them stop at start until fetched "
             "(harness weights fetch NAME); the synthetic backbone needs none")
    for w in f.weights:
        if w.problem and w.problem != "missing":
            warn(f"weights {w.name}: {w.problem}")
    for a in f.assets:
        if a.problem:
            (error if a.shipped else warn)(f"asset {a.name}: {a.problem}")
    for v in f.versions:
        if v.installed is None:
            error(f"{v.dist} is not installed (required {v.required or 'any'}): make install")
        elif not v.ok:
            why = (" : the SB3/SBX internals the harness uses are checked only for the pinned versions "
                   "(tests/test_sb3_contract.py)" if v.dist in CONTRACT_PINNED else "")
            warn(f"{v.dist} {v.installed} is outside the project's requirement {v.required}{why}")
    for p in f.probes:
        if p.error:
            error(f"{p.what} could not be built: {p.error}")
    if f.internals_missing:
        error(f"SB3/SBX internals the harness relies on are missing: {', '.join(f.internals_missing)} "
              "(runtime.agents.LIBRARY_INTERNALS; install the pinned versions: make install)")
    if f.affinity and f.cpus and len(f.affinity) < f.cpus:
        warn(f"this process may use {len(f.affinity)} of {f.cpus} CPUs (affinity): runs here are slower and not "
             "bitwise comparable with unpinned ones")
    return out


def exit_code(found: list[Finding]) -> int:
    """1 when a default run could not start (an error), else 0."""
    return 1 if any(x.level == "error" for x in found) else 0


# ------------------------------------------------------------------------------------------------ the screen


def _ranges(cpus: list[int]) -> str:
    """[0, 1, 2, 5] -> ``0-2,5``."""
    parts: list[str] = []
    for c in cpus:
        if parts and "-" not in parts[-1] and int(parts[-1]) == c - 1:
            parts[-1] = f"{parts[-1]}-{c}"
        elif parts and "-" in parts[-1] and int(parts[-1].split("-")[1]) == c - 1:
            parts[-1] = f"{parts[-1].split('-')[0]}-{c}"
        else:
            parts.append(str(c))
    return ",".join(parts)


def render(f: Facts, found: list[Finding]) -> str:
    """The screen: one block per item, then the warnings and errors, then the verdict."""
    lines = ["mvr-harness doctor: what a run on this machine would use"]

    def row(label: str, text: str) -> None:
        lines.append(f"{label:<10} {text}")

    gpus = "; ".join(f.gpus) or ("an NVIDIA device node, no nvidia-smi" if f.nvidia_device else "none")
    row("machine", f"{f.system}, Python {f.python}; {f.cpus} CPUs, {len(f.affinity)} usable "
        f"(affinity {_ranges(f.affinity) or '?'}); GPU: {gpus}")
    j = f.jax
    if j.error:
        row("agent", f"JAX {j.version or '?'} (jaxlib {j.jaxlib or 'missing'}): cannot start: {j.error}")
    else:
        plugin = j.cuda_plugin or "CPU-only"
        row("agent", f"SBX on JAX {j.version} (jaxlib {j.jaxlib}, {plugin}): backend {j.backend}, "
            f"devices {', '.join(j.devices)}")
    flags = [f"JAX_PLATFORMS={j.platforms_env}"] if j.platforms_env else []
    flags += [f"XLA_FLAGS={j.xla_flags}"] if j.xla_flags else []
    if flags:
        row("", "; ".join(flags))
    t = f.torch
    if t.error:
        row("VLM", f"torch cannot be imported: {t.error}")
    else:
        build = f"CUDA {t.cuda_build}" if t.cuda_build else "CPU build"
        dev = ", ".join(t.devices) if t.cuda_available else "cpu"
        row("VLM", f"torch {t.version} ({build}, cuDNN {t.cudnn or 'none'}), {t.threads} threads; "
            f"vlm.device=auto -> {'cuda: ' + dev if t.cuda_available else 'cpu'}")
    g = f.gl
    if g.error:
        row("GL", f"{g.backend or 'none'} ({g.reason}): test render failed: {g.error}")
    elif g.ms_per_frame is None or g.first_ms is None:
        row("GL", f"{g.backend or 'none'} ({g.reason}); no test render")
    else:
        row("GL", f"{g.backend} ({g.reason}); test render {g.size}x{g.size}: {g.ms_per_frame:.1f} ms/frame "
            f"(first frame with context {g.first_ms:.0f} ms)")
    for i, w in enumerate(f.weights):
        text = f"{w.name:<34} " + (f"{w.where}: {w.path}" if w.path else f"{w.problem}  ({w.fix})")
        row("weights" if i == 0 else "", text)
    for i, a in enumerate(f.assets):
        text = f"{a.name:<34} " + (f"{a.where}: {a.path} (sha256 ok)" if a.path else f"{a.problem}")
        row("assets" if i == 0 else "", text)
    vers = [f"{v.dist} {v.installed or 'MISSING'}" + (f" ({v.required})" if v.required else "")
            + ("" if v.ok else " !") for v in f.versions]
    for i in range(0, len(vers), 4):
        row("versions" if i == 0 else "", "; ".join(vers[i:i + 4]))
    built = [f"{p.what} {p.seconds:.1f} s" if p.seconds is not None else f"{p.what} FAILED" for p in f.probes]
    if built:
        row("builds", "; ".join(built))
    if f.internals_checked or f.internals_missing:
        row("internals", f"{f.internals_checked} SB3/SBX internals checked on the agent: "
            + (", ".join(f.internals_missing) + " missing" if f.internals_missing else "all present"))
    for x in found:
        lines.append(f"{x.level.upper() + ':':<10} {x.text}")
    code = exit_code(found)
    n_warn = sum(x.level == "warning" for x in found)
    verdict = ("a default run can start here" if code == 0 else "a default run could not start here")
    lines.append(f"{'result':<10} {verdict} ({n_warn} warning{'s' if n_warn != 1 else ''}; exit {code})")
    return "\n".join(lines)


def run_doctor(args: argparse.Namespace | None = None) -> int:
    """Probe, print the screen, return the exit status."""
    facts = collect()
    found = findings(facts)
    print(render(facts, found), flush=True)
    return exit_code(found)


def add_doctor_cli(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``doctor`` to argparse subparsers; ``args.handler(args)`` runs it."""
    p = subparsers.add_parser("doctor", help="what a run here would use (JAX/torch devices, GL, weights, assets, "
                                             "versions) and what is missing; exit 1 if a default run could not start")
    p.set_defaults(handler=run_doctor)
    return p
