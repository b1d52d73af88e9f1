"""Stops that keep work: SIGINT/SIGTERM at a random step write a checkpoint, exit 75, and the rerun ends identical
to an uninterrupted run; a second signal stops at once (130/143) naming what is kept; a stopped sweep resumes."""

import json
import random
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from runtime.stops import EXIT_STOPPED, RunStopped, StopRequest, stop_on_signals
from tests.runtime.test_resume import harness, method_run, results

ROOT = Path(__file__).resolve().parents[2]


def test_messages_say_what_was_kept():
    p = Path("runs/x/seed0")
    clean = RunStopped(p, "SIGTERM", 352, 352)
    assert clean.exit_code == EXIT_STOPPED == 75
    assert str(clean) == "runs/x/seed0: stopped by SIGTERM at step 352: checkpoint at step 352 written; rerun the " \
                         "same command to resume"
    now = RunStopped(p, "SIGINT", 736, 400, immediate=True)
    assert now.exit_code == 130 and RunStopped(p, "SIGTERM", 1, None, immediate=True).exit_code == 143
    assert "a second SIGINT at step 736: the checkpoint at step 400 is kept, steps 400-736 are lost" in str(now)
    lost = RunStopped(p, "SIGINT", 352, None, immediate=True)
    assert "no checkpoint was written, so steps 0-352 are lost; a rerun starts from step 0" in str(lost)


def test_first_signal_asks_second_interrupts_and_handlers_are_restored():
    before = signal.getsignal(signal.SIGTERM)
    with stop_on_signals() as stop:
        with stop_on_signals() as inner:
            assert inner is stop  # one request for nested blocks (harness run over several tasks)
        signal.raise_signal(signal.SIGTERM)
        assert stop.signal == "SIGTERM"
        with pytest.raises(KeyboardInterrupt):
            signal.raise_signal(signal.SIGINT)
    assert signal.getsignal(signal.SIGTERM) is before


def test_an_ignored_signal_stays_ignored():
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with stop_on_signals() as stop:
            signal.raise_signal(signal.SIGINT)
            assert stop.signal is None and signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, old)
    assert isinstance(StopRequest().signal, type(None))


def _has_eval_row(run_path: Path) -> bool:
    path = run_path / "eval.csv"
    return path.exists() and len(path.read_text().splitlines()) >= 2


def _signal_at_random_step(args, run_path, sig, rng, second=False):
    """Start ``harness run``; once its first evaluation row exists, wait a random fraction of a second and send
    ``sig`` (twice, quickly, with ``second``); return (exit code, output)."""
    proc = harness(*args)
    out: dict = {}

    def send():
        deadline = time.time() + 400
        while not _has_eval_row(run_path) and proc.poll() is None and time.time() < deadline:
            time.sleep(0.02)
        time.sleep(rng.uniform(0.0, 0.3))
        proc.send_signal(sig)
        if second:
            time.sleep(0.05)
            proc.send_signal(sig)
        out["log"] = proc.communicate(timeout=600)[0]

    thread = threading.Thread(target=send, daemon=True)
    thread.start()

    def join():
        thread.join(700)
        return proc.returncode, out.get("log", "")

    return join


@pytest.mark.parametrize("method, sig", [("task-only", signal.SIGINT), ("mvr", signal.SIGTERM)])
def test_a_signal_at_a_random_step_checkpoints_and_the_rerun_equals_an_uninterrupted_run(method, sig, tmp_path):
    from runtime.config import resolve_config
    from runtime.runs import run_dir
    from runtime.training import train

    values, args = method_run(method)
    values = {**values, "steps": 1216, "checkpoint.every": 100_000}  # the stop's checkpoint is the run's only one
    args = [*args, "--steps", "1216", "--set", "checkpoint.every=100000"]
    cfg = resolve_config({**values, "out": str(tmp_path / "stopped")})
    join = _signal_at_random_step([*args, "--out", cfg.out], run_dir(cfg), sig, random.Random(f"{method}{sig}"))
    whole = train(resolve_config({**values, "out": str(tmp_path / "whole")}), log=lambda *_: None)
    code, log = join()
    assert code == EXIT_STOPPED, log
    state = json.loads((run_dir(cfg) / "checkpoint" / "state.json").read_text())
    step = state["step"]
    assert 304 <= step < 1216 and not (run_dir(cfg) / "summary.json").exists()
    assert f"stopped by {sig.name} at step {step}: checkpoint at step {step} written; rerun the same command" in log
    notes: list[str] = []
    resumed = train(cfg, log=notes.append)
    assert resumed.status == "resumed" and any(f"from step {step}" in n for n in notes), notes
    assert results(resumed.path) == results(whole.path)


def test_a_second_signal_stops_at_once_and_says_what_is_kept(tmp_path):
    values, args = method_run("task-only")
    run = tmp_path / "cw10/window-close/task-only/seed0"
    code, log = _signal_at_random_step([*args, "--out", str(tmp_path)], run, signal.SIGINT, random.Random(3),
                                       second=True)()
    assert code in (130, EXIT_STOPPED), log  # (the first may have finished its checkpoint before the second came)
    if code == 130:
        assert "stopped by a second SIGINT" in log and ("the checkpoint at step 304 is kept" in log
                                                        or "no checkpoint was written" in log), log
    rerun = subprocess.run([sys.executable, "-m", "harness.cli", *args, "--out", str(tmp_path)], capture_output=True,
                           text=True, cwd=ROOT, timeout=600)
    assert rerun.returncode == 0, rerun.stdout + rerun.stderr
    said = rerun.stdout + rerun.stderr
    assert "[resume]" in said or "has no checkpoint to resume: starting from step 0" in said


@pytest.mark.slow
def test_a_sweep_stopped_with_sigterm_resumes_every_run(tmp_path):
    from tests.harness.test_sweep import TINY as SWEEP_TINY

    grid = ["sweep", "--tasks", "window-close", "--methods", "task-only", "--seeds", "0-1", *SWEEP_TINY,
            "--set", "checkpoint.every=100000", "--out", str(tmp_path), "--workers", "2"]
    proc = harness(*grid, cwd=ROOT)
    deadline = time.time() + 400
    while sum(_has_eval_row(p.parent) for p in tmp_path.glob("cw10/*/*/seed*/eval.csv")) < 2:
        assert proc.poll() is None, proc.stdout.read()
        assert time.time() < deadline, "the runs did not start in time"
        time.sleep(0.1)
    proc.send_signal(signal.SIGTERM)
    log = proc.communicate(timeout=400)[0]
    assert proc.returncode == EXIT_STOPPED, log
    steps = {}
    for seed in (0, 1):
        run = tmp_path / f"cw10/window-close/task-only/seed{seed}"
        if (run / "summary.json").exists():
            continue  # finished before the stop
        steps[seed] = json.loads((run / "checkpoint" / "state.json").read_text())["step"]
    assert steps, log
    rerun = subprocess.run([sys.executable, "-m", "harness.cli", *grid], capture_output=True, text=True, cwd=ROOT,
                           timeout=600)
    assert rerun.returncode == 0, rerun.stdout + rerun.stderr
    for seed, step in steps.items():
        logs = "".join(p.read_text() for p in tmp_path.rglob("*.log"))
        assert f"seed{seed} from step {step}" in logs, logs[-3000:]
