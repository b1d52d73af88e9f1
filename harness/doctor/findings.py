"""The verdict of `harness doctor` on its `Facts`: a warning line per mismatch, an error line per thing that stops a
default run (`findings`), and the exit status (`exit_code`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from harness.doctor.facts import Facts

CONTRACT_PINNED = ("sbx-rl", "stable-baselines3", "sb3-contrib")
"""Pinned because runtime/agents/ relies on their internals (tests/runtime/test_sb3_contract.py)."""
FIX_CUDA = "make install ACCEL=cuda"


@dataclass(frozen=True)
class Finding:
    """A warning (the run starts, but not as one would expect) or an error (a default run could not start)."""

    level: Literal["warning", "error"]
    text: str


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
                   "(tests/runtime/test_sb3_contract.py)" if v.dist in CONTRACT_PINNED else "")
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
