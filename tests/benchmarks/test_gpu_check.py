"""benchmarks/gpu_check.py: its ``--cpu --tiny`` mode runs every part end to end and writes the JSON and Markdown
summary (no GPU here: the GPU mode's sizes and time limits are checked as data); failures and overruns are named."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "benchmarks" / "gpu_check.py"


def _module() -> Any:
    spec = importlib.util.spec_from_file_location("gpu_check", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    out = tmp_path_factory.mktemp("gpu-check")
    proc = subprocess.run([sys.executable, str(SCRIPT), "--cpu", "--tiny", "--out", str(out)], capture_output=True,
                          text=True, timeout=600, cwd=str(ROOT))
    assert proc.returncode == 0, proc.stderr[-2000:]
    return {"json": json.loads((out / "gpu_check.json").read_text()), "md": (out / "gpu_check.md").read_text(),
            "out": out}


@pytest.mark.slow
def test_cpu_tiny_runs_every_part_and_writes_the_summary(tiny: dict[str, Any]) -> None:
    summary, md = tiny["json"], tiny["md"]
    parts = summary["parts"]
    assert summary["mode"] == "tiny" and summary["cpu"] and set(parts) == {"tqc_default", "render", "viclip", "run"}
    assert not [k for k, v in parts.items() if "error" in v]
    assert parts["tqc_default"]["backend"] == "cpu" and parts["tqc_default"]["updates_per_s"] > 0
    render = parts["render"]
    assert render["views"] == ["az000", "az090", "az180", "az270"] and render["ms_per_frame"] > 0
    assert not render["blank"] and render["size"] == 64
    assert parts["viclip"]["device"] == "cpu" and parts["viclip"]["clips_per_s"] > 0
    assert not parts["viclip"]["full_size"] and parts["viclip"]["dtype"] == "float32"
    run = parts["run"]
    assert run["steps"] == 1_200 and run["env_steps_per_s"] > 0
    for activity in ("rendering", "encoding", "agent updates", "reward model (fits, relabeling)", "evaluation"):
        assert run["seconds"][activity] > 0, activity
    assert sum(run["shares"].values()) == pytest.approx(1.0, abs=1e-6)
    proj = run["projection"]
    assert proj["minutes_1M"] > 0 and proj["paper_minutes_1M"] == 25.0 and proj["fits_measured"] >= 1
    assert summary["machine"]["jax_backend"] == "cpu" and summary["wall_s"] < 300
    assert (Path(run["run_dir"]) / "summary.json").is_file() and tiny["out"] in Path(run["run_dir"]).parents
    for heading in ("## TQC updates", "## Rendering", "## ViCLIP-L encoding", "## MVR run", "Projected 1M-step run"):
        assert heading in md, heading
    assert "not a benchmark" in md


def test_the_gpu_mode_fits_in_8_minutes_at_the_papers_sizes() -> None:
    gc = _module()
    paper = gc.SIZES["paper"]
    assert sum(paper["timeouts"].values()) <= 450  # + start-up and the machine probe < 480 s
    assert (paper["tqc"]["net"], paper["tqc"]["layers"], paper["tqc"]["batch"]) == (256, 3, 256)
    assert paper["render"]["size"] == 224 and paper["viclip"]["batch"] == 32 and paper["viclip"]["config"] == {}
    assert paper["run"]["n_envs"] == 8


def test_a_part_that_overruns_or_fails_is_named(tmp_path: Path) -> None:
    gc = _module()
    over = gc._child("viclip", "tiny", True, False, timeout=0.5, out=tmp_path)
    assert over["error"].startswith("over its") and over["error"].endswith("s limit")
    summary = {"mode": "paper", "cpu": False, "wall_s": 1.0,
               "machine": {"date": "d", "host": "h", "system": "s", "cpus": 1, "gpus": [], "torch": "t",
                           "torch_cuda": None, "jax": "j", "jax_backend": "gpu", "mujoco_gl": "egl"},
               "parts": {"tqc_default": {"error": "boom"}, "render": {"error": "no EGL"}, "run": over}}
    md = gc.markdown(summary)
    assert "| tqc_default | failed: boom |" in md and "failed: no EGL" in md and "failed: over its" in md
    assert "## ViCLIP-L encoding" not in md  # a part not run is not reported
