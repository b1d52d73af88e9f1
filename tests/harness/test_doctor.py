"""``harness doctor``: the screen on this machine, a warning for each mismatch, exit 1 when a default run could not
start; the warnings and errors are checked on hand-built facts (a GPU machine is simulated, not needed)."""

from __future__ import annotations

from pathlib import Path

import pytest

import core.assets as assets
import harness.doctor as doctor
from harness.cli import main
from harness.doctor import (
    FIX_CUDA,
    Facts,
    GlFacts,
    JaxFacts,
    Located,
    Probe,
    TorchFacts,
    VersionFact,
    exit_code,
    findings,
    probe_jax,
    probe_torch,
    probe_versions,
    render,
)

MESH = "humanoidbench/h1_ankle_link.stl"


def healthy_cpu() -> Facts:
    """A CPU machine where everything a default run needs is in place."""
    return Facts(
        python="3.11.7", system="Linux x86_64", cpus=4, affinity=[0, 1, 2, 3],
        jax=JaxFacts(version="0.10.2", jaxlib="0.10.2", backend="cpu", devices=["cpu:0"]),
        torch=TorchFacts(version="2.13.0+cpu", threads=4),
        gl=GlFacts(backend="osmesa", reason="auto", first_ms=300.0, ms_per_frame=5.0),
        weights=[Located("viclip-l", "cache", "/c/viclip.pth")],
        assets=[Located(MESH, "package data", "/p/mesh.stl", shipped=True)],
        versions=[VersionFact("sbx-rl", "0.28.0", ">=0.28.0,<0.29"), VersionFact("numpy", "2.4.6", ">=1.26")],
        probes=[Probe("SBX TQC agent", seconds=1.0)], internals_checked=10)


def gpu_machine(**torch_kw: object) -> Facts:
    f = healthy_cpu()
    f.gpus, f.nvidia_device = ["NVIDIA H100 80GB HBM3, 81559 MiB, 550.54"], True
    f.gl.backend = "egl"
    f.torch = TorchFacts(**{"version": "2.13.0", "cuda_build": "12.8", "cuda_available": True,
                            "devices": ["NVIDIA H100"], "cudnn": "91000", "threads": 16, **torch_kw})
    return f


def texts(f: Facts, level: str | None = None) -> list[str]:
    return [x.text for x in findings(f) if level is None or x.level == level]


# ------------------------------------------------------------------------------------ this machine


def test_doctor_prints_every_item_and_exits_0_here(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["doctor"]) == 0
    out = capsys.readouterr().out
    labels = [line.split()[0] for line in out.splitlines()[1:] if line and not line.startswith(" ")]
    for label in ("machine", "agent", "VLM", "GL", "weights", "assets", "versions", "builds", "internals", "result"):
        assert label in labels, (label, out)
    # the builds the doctor reads on whatever machine runs this (a GPU server's differ from a laptop's)
    facts = Facts()
    probe_jax(facts)
    probe_torch(facts)
    probe_versions(facts)
    assert f"backend {facts.jax.backend}" in out and (facts.jax.cuda_plugin or "CPU-only") in out
    assert f"torch {facts.torch.version}" in out
    assert "usable (affinity" in out and "ms/frame" in out
    assert f"{MESH}    package data: " in out and "(sha256 ok)" in out  # the shipped mesh, nowhere else
    sbx = next(v for v in facts.versions if v.dist == "sbx-rl")
    assert f"sbx-rl {sbx.installed} ({sbx.required})" in out and "all present" in out
    assert "harness weights fetch viclip-l" in out or "viclip-l " in out
    assert out.strip().splitlines()[-1].startswith("result") and out.strip().endswith("exit 0)")


def test_doctor_exits_1_when_a_default_run_could_not_start(monkeypatch: pytest.MonkeyPatch, tmp_path: Path,
                                                           capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.delenv(assets.ASSETS_ENV, raising=False)
    monkeypatch.setenv(assets.CACHE_ENV, str(tmp_path / "cache"))
    monkeypatch.setattr(assets, "PACKAGE_DATA", tmp_path / "lost")  # a broken install: the shipped mesh is gone
    monkeypatch.setattr(doctor, "probe_gl", lambda facts, size=0: None)  # (not what this test is about)
    assert main(["doctor"]) == 1
    out, err = capsys.readouterr()
    assert err == ""  # the verdict, not a crash
    errors = [line for line in out.splitlines() if line.startswith("ERROR:")]
    assert any(f"asset {MESH}" in e and "broken install" in e for e in errors), out
    assert any("env humanoid/stand could not be built" in e for e in errors), out
    assert "a default run could not start here" in out and out.strip().endswith("exit 1)")


def test_a_broken_gl_is_reported_not_fatal(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("MUJOCO_GL", "no-such-backend")  # mujoco refuses it in the render child
    facts = Facts()
    doctor.probe_gl(facts, size=32)
    assert facts.gl.error and "\n" not in facts.gl.error and facts.gl.ms_per_frame is None
    assert facts.gl.backend == "no-such-backend" and "MUJOCO_GL set" in facts.gl.reason


def test_check_internals_sees_a_renamed_internal(monkeypatch: pytest.MonkeyPatch) -> None:
    from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

    model = doctor.tiny_agent()
    parts = [model, model.policy, model.replay_buffer]
    checked, missing = doctor.check_internals(parts)
    assert checked >= 8 and missing == []
    monkeypatch.delattr(OffPolicyAlgorithm, "_sample_action")
    assert doctor.check_internals(parts)[1] == ["TQC._sample_action"]


def test_requirements_are_the_checkouts_pins() -> None:
    reqs = doctor.requirements()
    assert reqs["sbx-rl"] == ">=0.28.0,<0.29" and reqs["stable-baselines3"] == ">=2.9.2,<2.10"
    assert VersionFact("sbx-rl", "0.28.3", reqs["sbx-rl"]).ok and not VersionFact("sbx-rl", "0.29.0", reqs["sbx-rl"]).ok
    assert not VersionFact("x", None, "").ok and VersionFact("x", "1.0", "").ok


# ------------------------------------------------------------------------------------ the findings


def test_a_healthy_machine_has_nothing_to_say() -> None:
    f = healthy_cpu()
    assert findings(f) == [] and exit_code(findings(f)) == 0
    screen = render(f, findings(f))
    assert "a default run can start here (0 warnings; exit 0)" in screen and "affinity 0-3" in screen


def test_cuda_torch_with_cpu_jaxlib_warns() -> None:
    warnings = texts(gpu_machine(), "warning")
    assert any(w.startswith("CUDA torch with a CPU jaxlib") and FIX_CUDA in w for w in warnings), warnings
    assert any("jaxlib is CPU-only" in w for w in warnings), warnings
    assert exit_code(findings(gpu_machine())) == 0  # it runs, just slowly


def test_a_full_gpu_setup_has_nothing_to_say() -> None:
    f = gpu_machine()
    f.jax = JaxFacts(version="0.10.2", jaxlib="0.10.2", backend="gpu", devices=["cuda:0 NVIDIA H100"],
                     cuda_plugin="jax-cuda12-plugin 0.10.2")
    assert findings(f) == []


def test_cuda_plugin_that_does_not_start_and_jax_platforms_are_told_apart() -> None:
    f = gpu_machine()
    f.jax.cuda_plugin = "jax-cuda12-plugin 0.10.2"
    assert any("jax-cuda12-plugin 0.10.2 is installed but JAX runs on cpu" in w for w in texts(f))
    f.jax.cuda_plugin, f.jax.platforms_env = None, "cpu"
    assert any("JAX_PLATFORMS=cpu" in w for w in texts(f))


def test_gpu_with_a_cpu_torch_or_without_torch_cuda_warns() -> None:
    cpu_torch = texts(gpu_machine(cuda_build=None, cuda_available=False, devices=[]))
    assert any("torch 2.13.0 is a CPU build" in w for w in cpu_torch), cpu_torch
    no_driver = texts(gpu_machine(cuda_available=False, devices=[]))
    assert any("built for CUDA 12.8 but sees no GPU" in w for w in no_driver), no_driver
    f = gpu_machine(cuda_available=False, devices=[])
    f.jax.backend = "gpu"
    assert any("JAX uses the GPU but torch does not" in w for w in texts(f))


def test_no_gl_warns_and_osmesa_on_a_gpu_warns() -> None:
    f = healthy_cpu()
    f.gl = GlFacts(backend="osmesa", reason="auto", error="mujoco.FatalError: OSMesa: failed to create context")
    (only,) = findings(f)
    assert only.level == "warning" and only.text.startswith("no working offscreen GL (osmesa")
    assert exit_code([only]) == 0
    f = gpu_machine()
    f.gl.backend = "osmesa"
    assert any("MVR_HARNESS_GL=egl" in w for w in texts(f))


def test_versions_outside_the_pins_warn_and_missing_ones_stop() -> None:
    f = healthy_cpu()
    f.versions = [VersionFact("sbx-rl", "0.29.1", ">=0.28.0,<0.29"), VersionFact("numpy", "1.20", ">=1.26")]
    warnings = texts(f, "warning")
    assert any("sbx-rl 0.29.1 is outside" in w and "test_sb3_contract" in w for w in warnings), warnings
    assert any("numpy 1.20 is outside" in w and "test_sb3_contract" not in w for w in warnings), warnings
    assert exit_code(findings(f)) == 0
    f.versions.append(VersionFact("mujoco", None, ">=3.2"))
    assert texts(f, "error") == ["mujoco is not installed (required >=3.2): make install"]
    assert exit_code(findings(f)) == 1


def test_errors_that_stop_a_default_run() -> None:
    cases = {
        "jax": lambda f: setattr(f, "jax", JaxFacts(error="RuntimeError: Unable to initialize backend 'cuda'",
                                                      platforms_env="cuda")),
        "torch": lambda f: setattr(f, "torch", TorchFacts(error="ImportError: libtorch_cpu.so")),
        "asset": lambda f: setattr(f, "assets", [Located(MESH, problem="not found", shipped=True)]),
        "probe": lambda f: f.probes.append(Probe("env cw10/window-close", error="ImportError: metaworld")),
        "internals": lambda f: setattr(f, "internals_missing", ["TQC._sample_action"]),
    }
    for name, breaks in cases.items():
        f = healthy_cpu()
        breaks(f)
        errors = texts(f, "error")
        assert len(errors) == 1 and exit_code(findings(f)) == 1, (name, findings(f))
        assert "\n" not in errors[0]
        assert f"ERROR:     {errors[0]}" in render(f, findings(f)), name


def test_missing_weights_and_downloadable_assets_only_warn() -> None:
    f = healthy_cpu()
    f.weights = [Located("viclip-l", problem="missing", fix="harness weights fetch viclip-l"),
                 Located("viclip-b", problem="WeightsVerificationError: truncated",
                         fix="harness weights fetch viclip-b")]
    f.assets.append(Located("big/thing.bin", problem="not found", shipped=False))
    warnings = texts(f, "warning")
    assert len(warnings) == 3 and exit_code(findings(f)) == 0
    assert warnings[0].startswith("no weights for viclip-l:")
    assert "weights viclip-b: WeightsVerificationError" in warnings[1]
    assert "harness weights fetch viclip-l" in render(f, findings(f))


def test_a_pinned_process_warns() -> None:
    f = healthy_cpu()
    f.affinity = [2]
    assert texts(f) == ["this process may use 1 of 4 CPUs (affinity): runs here are slower and not bitwise "
                        "comparable with unpinned ones"]
    assert "affinity 2)" in render(f, findings(f))
