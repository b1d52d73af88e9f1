"""``harness doctor``: one screen of what a run on this machine would use, and what is missing.

It probes (`collect`) the JAX backend and devices the agent trains on, torch's device and CUDA/cuDNN versions for
the VLM, the offscreen GL backend with a test render, cores and CPU affinity, where VLM weights and data assets
resolve from, and the versions of the libraries pyproject.toml pins; it builds a tiny SBX agent and the default
suites' envs, and checks `runtime.agents.LIBRARY_INTERNALS` on the agent. `findings` turns the facts into one
warning line per mismatch (a CUDA torch beside a CPU jaxlib, no GL, a version outside its pin, ...) and an error
line for each thing that stops a default run; the exit status is 1 when there is an error, else 0.

One concept a module, each importing only those above it in this list; this package holds the command
(`collect`, `run_doctor`, `add_doctor_cli`) and re-exports the rest:

``facts``     `Facts` and its parts: what the probes found, as plain data
``probes``    the probes of this machine (`probe_machine`, `probe_jax`, `probe_torch`, `probe_gl`, weights, assets,
              versions against `requirements`)
``builds``    what a default run builds first, timed (`probe_runs`), and `check_internals` on the agent
``findings``  `findings`: the warnings and errors the facts call for; `exit_code`
``screen``    `render`: the screen
"""

from __future__ import annotations

import argparse
from typing import Any

from harness.doctor.builds import check_internals, probe_runs, tiny_agent
from harness.doctor.facts import RENDER_SIZE, Facts, GlFacts, JaxFacts, Located, Probe, TorchFacts, VersionFact
from harness.doctor.findings import CONTRACT_PINNED, FIX_CUDA, Finding, exit_code, findings
from harness.doctor.probes import (
    JAX_CUDA_PLUGINS,
    VERSIONED,
    gl_reason,
    probe_assets,
    probe_gl,
    probe_jax,
    probe_machine,
    probe_torch,
    probe_versions,
    probe_weights,
    requirements,
    short_error,
)
from harness.doctor.screen import render

__all__ = ["CONTRACT_PINNED", "FIX_CUDA", "JAX_CUDA_PLUGINS", "RENDER_SIZE", "VERSIONED", "Facts", "Finding",
           "GlFacts", "JaxFacts", "Located", "Probe", "TorchFacts", "VersionFact", "add_doctor_cli", "check_internals",
           "collect", "exit_code", "findings", "gl_reason", "probe_assets", "probe_gl", "probe_jax", "probe_machine",
           "probe_runs", "probe_torch", "probe_versions", "probe_weights", "render", "requirements", "run_doctor",
           "short_error", "tiny_agent"]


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
