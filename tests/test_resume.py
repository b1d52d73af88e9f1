"""End to end: a tiny real run; a run killed with SIGKILL after its first checkpoint resumes exactly."""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

TINY = [
    "run", "--suite", "cw10", "--task", "window-close", "--steps", "2400",
    "--set", "env.n_envs=2", "--set", "agent.learning_starts=200", "--set", "eval.every=800",
    "--set", "eval.episodes=1", "--set", "checkpoint.every=784",  # mid-episode: exercises the env replay
    "--set", "agent.batch_size=32", "--set", "agent.net_arch=32,32", "--set", "agent.buffer_size=10000",
    "--set", "agent.gradient_steps=2", "--set", "log.progress=false",
]
RUN = Path("cw10/window-close/task-only/seed0")


def harness(*args, **kw):
    return subprocess.Popen([sys.executable, "-m", "harness.cli", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"}, **kw)


def eval_rows(path):
    with open(path / "eval.csv") as f:
        return [{k: v for k, v in row.items() if k != "wall_s"} for row in csv.DictReader(f)]


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    out = tmp_path_factory.mktemp("uninterrupted")
    proc = harness(*TINY, "--out", str(out))
    log = proc.communicate(timeout=600)[0]
    assert proc.returncode == 0, log
    return out / RUN, log


def test_run_directory_holds_config_meta_eval_summary(uninterrupted):
    path, log = uninterrupted
    cfg = json.loads((path / "config.json").read_text())
    assert cfg["task"] == "window-close" and cfg["steps"] == 2400 and cfg["agent"]["net_arch"] == [32, 32]
    meta = json.loads((path / "meta.json").read_text())
    for pkg in ("python", "mujoco", "metaworld", "gymnasium", "jax", "sbx-rl", "torch"):
        assert meta["versions"][pkg], pkg
    assert "metaworld" in meta["env_version"] and meta["machine"]["cpus"] >= 1
    rows = eval_rows(path)
    assert [int(r["step"]) for r in rows] == [800, 1600, 2400]
    assert all(r["episodes"] == "1" for r in rows)
    summary = json.loads((path / "summary.json").read_text())
    assert summary["complete"] and summary["steps"] == 2400 and summary["evaluations"] == 3
    assert any((path / "tb").iterdir())
    assert f"{path}" in log


def test_rerunning_a_complete_run_skips_it(uninterrupted):
    path, _ = uninterrupted
    proc = harness(*TINY, "--out", str(path.parents[3]))
    log = proc.communicate(timeout=300)[0]
    assert proc.returncode == 0 and "[skip]" in log


def test_a_different_config_in_the_same_directory_is_refused(uninterrupted):
    path, _ = uninterrupted
    proc = harness(*TINY, "--set", "agent.gamma=0.9", "--out", str(path.parents[3]))
    log = proc.communicate(timeout=300)[0]
    assert proc.returncode == 2 and "different config" in log and "agent.gamma" in log


def test_sigkill_after_first_checkpoint_then_rerun_resumes_identically(uninterrupted, tmp_path):
    ref, _ = uninterrupted
    proc = harness(*TINY, "--out", str(tmp_path))
    state = tmp_path / RUN / "checkpoint" / "state.json"
    deadline = time.time() + 300
    while not state.exists() and proc.poll() is None and time.time() < deadline:
        time.sleep(0.05)
    assert state.exists(), proc.communicate()[0]
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not (tmp_path / RUN / "summary.json").exists()
    assert json.loads(state.read_text())["step"] == 784

    resumed = harness(*TINY, "--out", str(tmp_path))
    log = resumed.communicate(timeout=600)[0]
    assert resumed.returncode == 0, log
    assert "[resume]" in log and "from step 784" in log
    summary = json.loads((tmp_path / RUN / "summary.json").read_text())
    assert summary["steps"] == 2400
    # SBX on CPU is deterministic: the resumed run's evaluations equal the uninterrupted run's
    assert eval_rows(tmp_path / RUN) == eval_rows(ref)
