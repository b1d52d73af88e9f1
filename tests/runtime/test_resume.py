"""End to end: a tiny real run; a run killed with SIGKILL after its first checkpoint resumes exactly."""

import csv
import json
import os
import signal
import subprocess
import sys
import threading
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


@pytest.mark.slow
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


# One tiny run per method, the synthetic backbone's noise on: everything that shapes a run's future (the
# backbone's noise generator included) must be in the checkpoint for the resumed run to end identically.
TINY_RUN = {"steps": 608, "env.n_envs": 2, "agent.learning_starts": 200, "eval.every": 304, "eval.episodes": 1,
            "checkpoint.every": 304, "agent.batch_size": 32, "agent.net_arch": "32,32", "agent.buffer_size": 20000,
            "agent.gradient_steps": 1, "log.progress": False, "log.tensorboard": False,
            "vlm.backbone": "synthetic", "synthetic.noise": 0.05}
METHOD_RUNS = {  # humanoid episodes end early (falls), so filmed episodes come soon; task-only: MetaWorld mid-episode
    "task-only": ("cw10", "window-close", {}),
    "mvr": ("humanoid", "stand", {"mvr.render_every": 1, "mvr.segment_length": 16, "mvr.segment_stride": 16,
                                  "mvr.update_every": 300, "mvr.min_segments": 8, "mvr.pairs_per_epoch": 256,
                                  "mvr.batch_pairs": 64, "mvr.max_epochs": 3, "mvr.hidden": 32, "mvr.embed_dim": 16}),
    "vlm-rm": ("humanoid", "stand", {"vlm_rm.update_every": 300, "vlm_rm.render_every": 1, "vlm_rm.hidden": 32,
                                     "vlm_rm.max_epochs": 5}),
    "roboclip": ("humanoid", "stand", {"roboclip.update_every": 300}),
    "furl": ("humanoid", "stand", {"furl.render_every": 1, "furl.update_every": 300, "furl.hidden": 32,
                                   "furl.max_epochs": 3, "furl.proj_batch_size": 32, "furl.relay_segments": "20,30",
                                   "furl.relay_net_arch": "32,32"}),
}
TIMING = ("wall_s", "relabel_s", "fit_s", "wall_time_s")


AGENT_RUNS = {  # the other agents, small networks: SimBa's RSNorm under MVR's relabeling; CrossQ's batch statistics
    "simba-tqc": ("mvr", {"agent.net_arch": "32", "agent.critic_net_arch": "32,32"}),
    "crossq": ("task-only", {"agent.net_arch": "32,32", "agent.critic_net_arch": "64,64"}),
}
RESUME_CASES = [(m, "tqc") for m in METHOD_RUNS] + [(m, a) for a, (m, _) in AGENT_RUNS.items()]


def method_run(method, agent="tqc"):
    """(resolve_config's dict, the same run as ``harness run`` arguments) of ``method``'s tiny noisy run with
    ``agent`` (its `AGENT_RUNS` settings)."""
    suite, task, extra = METHOD_RUNS[method]
    sets = {**TINY_RUN, **extra}
    if agent != "tqc":
        sets = {**sets, "agent.name": agent, **AGENT_RUNS[agent][1]}
    args = ["run", "--method", method, "--suite", suite, "--task", task]
    for k, v in sets.items():
        args += ["--steps", str(v)] if k == "steps" else ["--set", f"{k}={str(v).lower() if v is False else v}"]
    return {"method": method, "suite": suite, "task": task, **sets}, args


def results(path):
    """eval.csv and updates.csv rows and summary.json, without wall-clock timings."""
    out = {}
    for name in ("eval.csv", "updates.csv"):
        with open(path / name) if (path / name).exists() else open(os.devnull) as f:
            out[name] = [{k: v for k, v in row.items() if k not in TIMING} for row in csv.DictReader(f)]
    out["summary"] = {k: v for k, v in json.loads((path / "summary.json").read_text()).items() if k not in TIMING}
    return out


def sigkill_after_first_checkpoint(args, run_path):
    """Start ``harness run`` and a thread that SIGKILLs it once its first checkpoint exists; join it for the
    checkpoint's state (meanwhile this process is free: the uninterrupted run trains here, on another core)."""
    proc = harness(*args)
    state = run_path / "checkpoint" / "state.json"
    seen: dict = {}

    def kill_at_checkpoint():
        deadline = time.time() + 300
        while not state.exists() and proc.poll() is None and time.time() < deadline:
            time.sleep(0.02)
        proc.send_signal(signal.SIGKILL)
        seen["log"] = proc.communicate()[0]
        seen["state"] = json.loads(state.read_text()) if state.exists() else None

    thread = threading.Thread(target=kill_at_checkpoint, daemon=True)
    thread.start()

    def join():
        thread.join(600)
        assert seen.get("state") is not None, seen.get("log")
        assert proc.returncode == -signal.SIGKILL and not (run_path / "summary.json").exists(), seen["log"]
        return seen["state"]

    return join


@pytest.mark.parametrize("method, agent", [pytest.param(m, a, marks=pytest.mark.slow) if m == "furl" else (m, a)
                                           for m, a in RESUME_CASES])  # furl: a second (relay) agent to compile
def test_sigkill_after_first_checkpoint_then_rerun_resumes_identically(method, agent, tmp_path):
    from runtime.config import resolve_config
    from runtime.runs import run_dir
    from runtime.training import train

    values, args = method_run(method, agent)
    cfg = resolve_config({**values, "out": str(tmp_path / "killed")})
    assert cfg.agent.name == agent and cfg.agent.policy_delay == (3 if agent == "crossq" else 1)  # its preset's
    assert cfg.agent.normalize_obs == (agent == "simba-tqc")
    killed = sigkill_after_first_checkpoint([*args, "--out", cfg.out], run_dir(cfg))
    whole = train(resolve_config({**values, "out": str(tmp_path / "whole")}), log=lambda *_: None)
    assert killed()["step"] == 304

    notes = []
    resumed = train(cfg, log=notes.append)  # the rerun of the same command
    assert resumed.status == "resumed" and any("[resume]" in n and "from step 304" in n for n in notes), notes
    ours, ref = results(resumed.path), results(whole.path)
    assert ours["summary"]["steps"] == 608 and len(ref["eval.csv"]) == 2
    if method != "task-only":
        assert len(ref["updates.csv"]) == 2  # updates before and after the checkpoint, on noisy scores
    # SBX on CPU is deterministic: the resumed run ends with the uninterrupted run's results
    assert ours == ref


@pytest.mark.slow
def test_a_second_run_of_a_directory_in_use_exits_2_at_once_and_the_first_ends_undisturbed(uninterrupted, tmp_path):
    ref, _ = uninterrupted
    first = harness(*TINY, "--out", str(tmp_path))
    state, lock = tmp_path / RUN / "checkpoint" / "state.json", tmp_path / RUN / ".lock"
    deadline = time.time() + 300
    while not state.exists() and first.poll() is None and time.time() < deadline:
        time.sleep(0.05)
    assert state.exists(), first.communicate()[0]
    assert lock.read_text().split()[0] == str(first.pid)  # the holder's pid (and host) in the lock file
    first.send_signal(signal.SIGSTOP)  # mid-run, holding the lock: the second start must not wait for it
    try:
        from harness.show import show

        assert f"training now (pid {first.pid} on " in show(tmp_path / RUN)
        t0 = time.time()
        second = subprocess.run([sys.executable, "-m", "harness.cli", *TINY, "--out", str(tmp_path)],
                                capture_output=True, text=True, timeout=120)
        took = time.time() - t0
    finally:
        first.send_signal(signal.SIGCONT)
    assert second.returncode == 2, second.stdout + second.stderr
    assert second.stderr.count("\n") == 1 and "Traceback" not in second.stderr, second.stderr
    assert "is in use" in second.stderr and f"pid {first.pid} on " in second.stderr, second.stderr
    log = first.communicate(timeout=600)[0]
    assert first.returncode == 0, log
    assert eval_rows(tmp_path / RUN) == eval_rows(ref)  # the first run's results, as if it had been alone
    summary = {k: v for k, v in json.loads((tmp_path / RUN / "summary.json").read_text()).items() if k not in TIMING}
    assert summary == {k: v for k, v in json.loads((ref / "summary.json").read_text()).items() if k not in TIMING}
    assert took < 60 and lock.read_text() == ""  # released at the end (a SIGKILL would release it too)
