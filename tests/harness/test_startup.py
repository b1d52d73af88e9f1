"""``harness --help`` and ``harness list ...`` answer at once: they import no torch, JAX or agent library.

Two checks: which heavy modules a command leaves imported (exact), and its wall time as a multiple of a bare
``python -c pass`` on the same machine (best of 3, interleaved with the baseline so a load on the machine weighs on
both). On the 2-core CI machine ``python -c pass`` takes 0.03 s, ``import torch`` alone 60x that, ``import jax``
50x; ``--help`` took 5x and ``list methods`` (which imports the tasks, so MuJoCo) 27x. The bounds fail on either
import and leave room for a loaded machine.
"""

from __future__ import annotations

import subprocess
import sys
import time

import pytest

HEAVY = ("torch", "jax", "flax", "optax", "stable_baselines3", "sb3_contrib", "sbx")
"""What neither ``--help`` nor a listing may import (seconds each)."""
HELP_RATIO = 20
"""``harness --help`` (and the light listings) within this many ``python -c pass``: with JAX they took 52x, with
torch 58-61x."""
LIST_RATIO = 45
"""``harness list tasks|methods`` (MuJoCo included) within this many ``python -c pass``: with JAX it took 66x, with
torch 71x."""

PROBE = """import contextlib, io, sys
from harness.cli import main
with contextlib.redirect_stdout(io.StringIO()):
    try:
        main(sys.argv[1:])
    except SystemExit:
        pass
print(",".join(m for m in {heavy!r} if m in sys.modules))
"""


def _imported(*argv: str) -> list[str]:
    """The `HEAVY` modules loaded after ``harness ARGV`` in a fresh interpreter."""
    out = subprocess.run([sys.executable, "-c", PROBE.format(heavy=HEAVY), *argv], capture_output=True, text=True,
                         check=True).stdout.strip()
    return [m for m in out.split(",") if m]


@pytest.mark.parametrize("argv", [
    ["--help"], ["list", "tasks"], ["list", "suites"], ["list", "methods"], ["list", "variants"], ["list", "agents"],
    ["list", "backbones"], ["list", "encoders"], ["config", "--help"], ["run", "--help"], ["weights", "--help"],
])
def test_help_and_listings_import_no_torch_jax_or_agent_library(argv):
    assert _imported(*argv) == []


def test_help_imports_no_task_method_or_mujoco():
    probe = PROBE.replace("{heavy!r}", repr(("mujoco", "tasks", "methods", "runtime.config")))
    out = subprocess.run([sys.executable, "-c", probe, "--help"], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def _best_ratio(argv: list[str], runs: int = 3) -> float:
    """Best wall time of ``harness ARGV`` over the best of ``python -c pass``, measured alternately."""
    command = [sys.executable, "-m", "harness.cli", *argv]
    baseline = [sys.executable, "-c", "pass"]
    best = {"cmd": float("inf"), "base": float("inf")}
    for _ in range(runs):
        for key, cmd in (("base", baseline), ("cmd", command)):
            t0 = time.perf_counter()
            subprocess.run(cmd, capture_output=True, check=True)
            best[key] = min(best[key], time.perf_counter() - t0)
    return best["cmd"] / best["base"]


@pytest.mark.parametrize("argv, bound", [
    (["--help"], HELP_RATIO), (["list", "agents"], HELP_RATIO), (["list", "methods"], LIST_RATIO),
    (["list", "tasks"], LIST_RATIO),
])
def test_help_and_listings_take_a_few_interpreter_starts(argv, bound):
    ratio = _best_ratio(argv)
    assert ratio < bound, f"harness {' '.join(argv)} took {ratio:.1f}x python -c pass (bound {bound}x)"


def test_a_lazy_commands_stub_says_what_its_parser_says():
    """``harness --help`` lists sweep and probe from `LAZY_COMMANDS`; chosen, they get their full parser."""
    import argparse

    from harness.cli import LAZY_COMMANDS, _parser

    def helps(parser: argparse.ArgumentParser) -> dict[str, str | None]:
        sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        return {c.dest: c.help for c in sub._choices_actions}

    stubs = helps(_parser())
    for name, text in LAZY_COMMANDS.items():
        full = _parser(name)
        assert stubs[name] == text == helps(full)[name]
        options = {o for a in full._subparsers._group_actions[0].choices[name]._actions for o in a.option_strings}
        assert {"sweep": "--spec", "probe": "--no-fit"}[name] in options


def test_a_lazy_commands_help_lists_its_options(capsys):
    from harness.cli import main

    for argv, option in ((["sweep", "--help"], "--spec"), (["probe", "--help"], "--no-fit")):
        with pytest.raises(SystemExit):
            main(argv)
        assert option in capsys.readouterr().out
