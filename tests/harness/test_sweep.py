"""Sweeps: grid expansion and counts, stable ids, run-directory labels, the local backend (two runs at once, a
killed sweep rerun), worker failures and retries, and the Ray backend on a real local cluster.

The training tests use tiny runs (400 steps, 32x32 networks); a shared fixture runs the killed-and-rerun
sweep once for two tests.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from harness.sweep import (
    GRIDS,
    Block,
    StateStore,
    SweepError,
    SweepSpec,
    add_sweep_arguments,
    core_shares,
    count_grid,
    expand,
    grid_names,
    observe,
    parse_seeds,
    run_id,
    run_local,
    spec_from_args,
    split_values,
)
from runtime.config import resolve_config
from runtime.runs import RunDir, atomic_write_json, column_name, run_dir


def tiny(steps: int) -> list[str]:
    """Sweep flags of tiny runs of ``steps`` steps (two evaluations: half-way and at the end)."""
    return ["--set", "env.n_envs=2", "--set", "agent.learning_starts=200", "--set", "agent.net_arch=32,32",
            "--set", "agent.batch_size=32", "--set", "agent.gradient_steps=1", "--set", "agent.buffer_size=10000",
            "--set", "eval.episodes=1", "--set", f"eval.every={steps // 2}", "--set", "log.progress=false",
            "--set", "log.tensorboard=false", "--steps", str(steps)]


TINY = tiny(1600)  # runs long enough to be stopped mid-run after their first evaluation (test_stops)
SHORT = tiny(400)  # the sweeps here: each run past learning_starts, trained and evaluated; start-up is most of it
ROOT = Path(__file__).resolve().parents[2]


def sweep_args(*argv: str) -> argparse.Namespace:
    p = argparse.ArgumentParser()
    add_sweep_arguments(p)
    return p.parse_args(list(argv))


def plan(*argv: str) -> list:
    return expand(spec_from_args(sweep_args(*argv)))


def harness(*args: str, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "harness.cli", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, cwd=ROOT,
                            env={**os.environ, "PYTHONUNBUFFERED": "1", **kw.pop("env", {})}, **kw)


# ------------------------------------------------------------------------------ expansion and ids


def test_seeds_parse_ranges_and_lists():
    assert parse_seeds("0-4") == (0, 1, 2, 3, 4)
    assert parse_seeds("0,2,5-6") == (0, 2, 5, 6)
    with pytest.raises(SweepError, match="0-4"):
        parse_seeds("a-b")


def test_two_tasks_three_methods_three_seeds_is_18_runs(tmp_path):
    runs = plan("--tasks", "window-close,faucet-close", "--methods", "task-only,mvr,vlm-rm", "--seeds", "0-2",
                "--out", str(tmp_path))
    assert len(runs) == 18
    assert len({r.id for r in runs}) == 18 and len({r.path for r in runs}) == 18
    assert {(r.cfg.task, r.cfg.method) for r in runs} == {(t, m) for t in ("window-close", "faucet-close")
                                                          for m in ("task-only", "mvr", "vlm-rm")}
    assert all(r.cfg.steps == 1_000_000 and r.cfg.budget == "paper" for r in runs)  # the task's paper budget


def test_variants_apply_only_to_methods_that_have_them(tmp_path):
    runs = plan("--tasks", "window-close", "--methods", "task-only,mvr", "--variants", "default,no-reg,sparse",
                "--out", str(tmp_path))
    assert sorted((r.cfg.method, r.cfg.variant or "") for r in runs) == [
        ("mvr", ""), ("mvr", "no-reg"), ("mvr", "sparse"), ("task-only", ""), ("task-only", "sparse")]
    with pytest.raises(SweepError, match="belongs to none of the methods task-only.*sparse"):
        plan("--tasks", "window-close", "--methods", "task-only", "--variants", "views-2")


@pytest.mark.parametrize("name, count", [
    ("main", (9 * 3 + 10 * 5) * 4), ("components", 4 * 3 * 5), ("views", 4 * 3 * 5), ("fixed-view", 4 * 3 * 5),
    ("pooling", 4 * 3 * 2), ("backbone", 4 * 3 * (1 + 3)), ("weight", 4 * 3 * 3), ("algorithms", 4 * 3 * 4),
    ("all-view", 4 * 3 * 3), ("reward-components", 4 * 3 * 3), ("hand-camera", 10 * 5 * 3),
    ("sparse", 10 * 5 * 3), ("furl", 9 * 3 * 2), ("oracle", 2 * 3 * 4), ("simba", 4 * 2 * 3),
])
def test_named_grid_counts_follow_the_paper(name, count):
    assert count_grid(name) == count


def test_named_grids_share_runs_and_the_paper_grid_is_their_union():
    main = {r.id for r in expand(SweepSpec(blocks=GRIDS["main"].blocks), check_methods=False)}
    weight = expand(SweepSpec(blocks=GRIDS["weight"].blocks), check_methods=False)
    shared = [r for r in weight if r.id in main]
    assert len(shared) == 4 * 3 and all(r.cfg.mvr.weight == 0.1 and r.cfg.variant is None and r.cfg.label is None
                                        for r in shared)
    # the harness's own checks are no paper study
    assert grid_names("paper") == tuple(g for g in GRIDS if g not in ("oracle", "oracle-ladder", "oracle-ladder-code"))
    with pytest.raises(SweepError, match="unknown grid 'mian'; named grids: main, components"):
        grid_names("mian")


def _weight(cfg) -> float | None:
    """The run's w, None for a method without a section (task-only has no w)."""
    return getattr(getattr(cfg, "mvr", None), "weight", None)


def test_value_axes_label_the_run_so_run_dirs_never_collide(tmp_path):
    runs = plan("--tasks", "stand", "--methods", "task-only,mvr", "--agents", "tqc,sac",
                "--set", "mvr.weight=0.01,0.1", "--out", str(tmp_path))
    got = sorted((r.cfg.method, r.cfg.variant, r.cfg.label or "", r.cfg.agent.name, _weight(r.cfg)) for r in runs)
    assert got == [
        ("mvr", None, "", "tqc", 0.1), ("mvr", None, "agent=sac", "sac", 0.1),
        ("mvr", None, "agent=sac+w=0.01", "sac", 0.01), ("mvr", None, "w=0.01", "tqc", 0.01),
        ("task-only", None, "", "tqc", None), ("task-only", None, "agent=sac", "sac", None),  # task-only has no w
    ]
    assert sorted(column_name(r.cfg.variant, r.cfg.label) or "" for r in runs) == [
        "", "", "default+agent=sac", "default+agent=sac", "default+agent=sac+w=0.01", "default+w=0.01"]
    assert len({r.path for r in runs}) == len(runs)
    runs = plan("--tasks", "stand", "--methods", "task-only,mvr", "--agents", "sac", "--backbones", "synthetic",
                "--seeds", "0")  # one value: a plain override, as `harness run --agent sac --backbone synthetic`
    assert [(r.cfg.variant, r.cfg.agent.name, r.cfg.vlm.backbone) for r in runs] == [(None, "sac", "synthetic")] * 2
    same = resolve_config({"suite": "humanoid", "task": "stand", "method": "mvr", "agent.name": "sac",
                           "vlm.backbone": "synthetic"}, paper_budget=10_000_000)
    assert runs[1].id == run_id(same)
    plain, labelled = plan("--tasks", "stand", "--methods", "mvr", "--variants", "views-2", "--set",
                           "mvr.weight=0.1,0.5", "--seeds", "0")  # the variant stays the method's own, the label apart
    assert [(r.cfg.variant, r.cfg.label) for r in (plain, labelled)] == [("views-2", None), ("views-2", "w=0.5")]
    assert labelled.path.parent.name == column_name("views-2", "w=0.5") == "views-2+w=0.5"
    assert plain.path.parent.name == "views-2"
    assert column_name("no-reg", None) == "no-reg" and column_name(None, None) is None


def test_methods_see_the_base_variant_of_a_labelled_one():
    from runtime.agents import agent_kind
    from runtime.run_parts import build_method
    from tasks import get_task

    cfg = resolve_config({"suite": "cw10", "task": "push", "method": "mvr", "variant": "views-2", "label": "w=0.5",
                          "mvr.weight": 0.5, "vlm.backbone": "synthetic"})
    method = build_method(cfg, get_task("cw10", "push"))
    assert method.cfg.variant == "views-2" and method.spec.n_views == 2 and method.shape.weight == 0.5
    assert run_dir(cfg).parent.name == "views-2+w=0.5"
    labelled = resolve_config({"method": "roboclip", "variant": "original", "label": "agent.gamma=0.9",
                               "agent.gamma": 0.9})
    assert agent_kind(labelled) == "ppo"


MOVED_AXIS_RUNS = {"cw10/push/mvr/default+vlm.synthetic_bias=az000=0.1/seed0": "1deee8ca86",
                   "cw10/push/mvr/default+vlm.synthetic_bias=az090=0.2/seed0": "3f64195e90",
                   "cw10/push/mvr/default+vlm=null+vlm.synthetic_bias=az000=0.1/seed0": "d975369822",
                   "cw10/push/mvr/default+vlm=null+vlm.synthetic_bias=az090=0.2/seed0": "9b1afe6584",
                   "cw10/push/task-only/seed0": "17e89505d0"}
"""The runs of axes over the synthetic instrument's options, as planned before they moved to ``synthetic.*``."""


@pytest.mark.parametrize("old", [True, False])
def test_axes_over_moved_keys_keep_their_labels_directories_and_ids(old):
    key = (lambda n: f"vlm.synthetic_{n}") if old else (lambda n: f"synthetic.{n}")
    runs = plan("--methods", "mvr,task-only", "--backbones", "synthetic", "--tasks", "push",
                "--set", f"{key('progress')}=task|null", "--set", f"{key('bias')}=az000=0.1|az090=0.2")
    assert {r.name: r.id for r in runs} == MOVED_AXIS_RUNS  # (task-only renders nothing: no synthetic axis)
    (fixed,) = plan("--methods", "mvr", "--backbones", "synthetic", "--tasks", "push", "--set", f"{key('noise')}=0.05")
    assert (fixed.name, fixed.id, fixed.cfg.synthetic.noise) == ("cw10/push/mvr/seed0", "99a4d4b973", 0.05)


def test_commas_split_values_except_for_tuple_and_string_keys():
    assert split_values("mvr.weight", "0.01,0.1,0.5") == ["0.01", "0.1", "0.5"]
    assert split_values("agent.net_arch", "32,32") == ["32,32"]
    assert split_values("agent.net_arch", "32,32|64,64") == ["32,32", "64,64"]
    assert split_values("synthetic.bias", "az180=0.3,az000=-0.1") == ["az180=0.3,az000=-0.1"]
    assert split_values("vlm.synthetic_bias", "az180=0.3,az000=-0.1") == ["az180=0.3,az000=-0.1"]  # its old key


def test_stable_id_same_across_processes_changes_with_results_not_with_out_or_log(tmp_path):
    over = {"suite": "cw10", "task": "push", "method": "mvr", "seed": 3, "steps": 20_000}
    cfg = resolve_config(over)
    code = ("from runtime.config import resolve_config; from harness.sweep import run_id; "
            f"print(run_id(resolve_config({over!r})))")
    other = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT,
                           env={**os.environ, "PYTHONHASHSEED": "123"})
    assert other.stdout.strip() == run_id(cfg)
    assert run_id(resolve_config({**over, "out": str(tmp_path), "log.progress": False})) == run_id(cfg)
    assert run_id(resolve_config({**over, "agent.gamma": 0.98})) != run_id(cfg)
    assert run_id(resolve_config({**over, "seed": 4})) != run_id(cfg)


def test_two_ids_in_one_run_directory_fail_before_running():
    block = Block(suites=("cw10",), tasks=("push",), methods=("task-only",))
    spec = SweepSpec(blocks=(block, block), block_sets=({}, {"agent.gamma": 0.9}))
    with pytest.raises(SweepError, match="would share the run directory .*agent.gamma.*grid axis"):
        expand(spec)


def test_unknown_names_fail_listing_the_valid_ones():
    with pytest.raises(SweepError, match="not registered.*nope.*registered methods: mvr, task-only"):
        plan("--tasks", "push", "--methods", "task-only,nope")
    with pytest.raises(SweepError, match="unknown task 'pushh'; valid tasks: .*cw10/push"):
        plan("--tasks", "pushh")
    with pytest.raises(SweepError, match="unknown config key 'mvr.wieght'.*mvr.weight"):
        plan("--tasks", "push", "--set", "mvr.wieght=0.1,0.5")
    with pytest.raises(SweepError, match="agent.name='ppo' is not valid; choose one of: tqc, sac"):
        plan("--tasks", "push", "--agents", "tqc,ppo")
    with pytest.raises(SweepError, match="seed is part of a run's identity; use --seeds"):
        plan("--tasks", "push", "--set", "seed=0,1")
    spec = SweepSpec(blocks=(Block(suites=("humanoid",), tasks=("stand",), methods=("mvr", "dreamer")),),
                     names=("future",))
    with pytest.raises(SweepError, match="grid future uses method.* not registered .*dreamer"):
        expand(spec)


def test_cli_filters_narrow_a_named_grid(tmp_path):
    runs = plan("--grid", "main", "--methods", "task-only,mvr", "--tasks", "window-close,stand", "--seeds", "0",
                "--out", str(tmp_path))
    assert sorted((r.cfg.task, r.cfg.method) for r in runs) == [
        ("stand", "mvr"), ("stand", "task-only"), ("window-close", "mvr"), ("window-close", "task-only")]
    runs = plan("--grid", "weight", "--set", "mvr.weight=0.5", "--tasks", "run", "--seeds", "0")
    assert [(r.cfg.variant, r.cfg.label) for r in runs] == [(None, "w=0.5")]  # a filter of the axis, still labelled
    assert runs[0].path.parent.name == "default+w=0.5"


def test_toml_spec_equals_the_same_grid_given_by_flags(tmp_path):
    spec = tmp_path / "grid.toml"
    spec.write_text(f"""
out = "{tmp_path / 'runs'}"
steps = 20000
[set]
"agent.batch_size" = 64
[[block]]
tasks = ["window-close", "faucet-close"]
methods = ["task-only", "mvr"]
backbones = ["synthetic"]
seeds = "0-1"
""")
    from_file = expand(spec_from_args(sweep_args("--spec", str(spec))))
    from_flags = plan("--tasks", "window-close,faucet-close", "--methods", "task-only,mvr", "--backbones",
                      "synthetic", "--seeds", "0-1", "--steps", "20000", "--set", "agent.batch_size=64",
                      "--out", str(tmp_path / "runs"))
    assert [r.id for r in from_file] == [r.id for r in from_flags] and len(from_file) == 8
    assert {(r.cfg.variant, r.cfg.label) for r in from_file} == {(None, None)}
    assert {r.cfg.vlm.backbone for r in from_file} == {"synthetic"}


def test_dry_run_lists_ids_tasks_methods_variants_seeds(tmp_path, capsys):
    from harness.cli import main

    assert main(["sweep", "--grid", "views", "--tasks", "stand", "--seeds", "0", "--out", str(tmp_path),
                 "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "id" in out and "variant" in out and "views-3" in out and "5 runs" in out
    assert not any(tmp_path.iterdir())  # nothing written
    assert main(["sweep", "--grid", "nope"]) == 2


def test_core_shares_split_cores_between_workers():
    assert core_shares(2, 1, [0, 1]) == [(0,), (1,)]
    assert core_shares(2, 2, [0, 1, 2, 3]) == [(0, 1), (2, 3)]
    assert core_shares(3, 1, [4, 5]) == [(4,), (5,), (4,)]  # oversubscribed: wrapped


def test_status_reads_run_directories(tmp_path):
    (run,) = plan("--tasks", "push", "--steps", "1600", "--out", str(tmp_path))
    store = StateStore.for_out(tmp_path)
    assert observe(run, store).state == "pending"
    rd = RunDir(run.path)
    from tasks import get_task

    rd.create(run.cfg, get_task(run.cfg.suite, run.cfg.task))
    atomic_write_json(rd.summary_path, {"complete": True, "steps": 1600, "wall_time_s": 3.0,
                                        "final": {"success_rate": 0.5, "return_mean": 10.0}})
    s = observe(run, store)
    assert (s.state, s.steps, s.final) == ("complete", 1600, 0.5)
    (other,) = plan("--tasks", "push", "--steps", "1600", "--set", "agent.gamma=0.9", "--out", str(tmp_path))
    assert other.path == run.path and observe(other, store).state == "conflict"


# ------------------------------------------------------------------------------ local backend


def _killed_worker(payload: dict) -> None:
    """A worker that dies like an OOM-killed process: after saying it runs, before recording a result."""
    StateStore(payload["state_root"]).update(payload["id"], state="running", pid=os.getpid())
    os.kill(os.getpid(), signal.SIGKILL)


def test_a_killed_worker_fails_its_run_after_the_retries(tmp_path):
    (run,) = plan("--tasks", "push", "--out", str(tmp_path))
    store = StateStore.for_out(tmp_path)
    events: list[tuple[str, str]] = []
    outcomes = run_local([run], store, workers=1, retries=1, target=_killed_worker,
                         progress=lambda r, state, detail="": events.append((state, detail)))
    assert [e[0] for e in events] == ["running", "retry", "running", "failed"]
    assert outcomes[run.id].state == "failed" and outcomes[run.id].attempts == 2
    assert "killed by SIGKILL" in outcomes[run.id].error
    assert store.read(run.id)["state"] == "failed"


def _locked_worker(payload: dict) -> None:
    """A worker that finds its run directory locked by another process (as `execute_run` records it)."""
    StateStore(payload["state_root"]).update(payload["id"], state="locked", attempt=payload["attempt"],
                                             error="in use: another process (pid 1 on here) is training this run")
    sys.exit(3)


@contextlib.contextmanager
def _held_by_another_process(path: Path):
    """``path``'s run lock held by a child process (as a ``harness run`` of it would) inside the block; its pid."""
    code = ("import sys; from pathlib import Path; from runtime.runs import run_lock\n"
            "with run_lock(Path(sys.argv[1])):\n    print('held', flush=True); sys.stdin.read()")
    proc = subprocess.Popen([sys.executable, "-c", code, str(path)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            text=True, cwd=ROOT)
    try:
        assert proc.stdout.readline().strip() == "held"
        yield proc.pid
    finally:
        proc.stdin.close()
        proc.wait(30)


def test_a_run_another_process_trains_is_reported_and_left_alone(tmp_path, capsys):
    from core.config import to_dict
    from harness.sweep.command import run_sweep
    from harness.sweep.workers import execute_run
    from runtime.runs import RunLocked

    args = sweep_args("--tasks", "push", "--steps", "1600", "--out", str(tmp_path))
    (run,) = expand(spec := spec_from_args(args))
    store = StateStore.for_out(tmp_path)
    with _held_by_another_process(run.path) as pid:
        status = observe(run, store)
        assert status.state == "locked" and f"pid {pid} on " in status.error
        assert run_sweep([run], spec, store, args) == 1  # not done, not crashed
        out = capsys.readouterr().out
        assert f"{run.id} {run.name}  locked: {run.path} is being trained by pid {pid}" in out, out
        assert "1 run(s) were being trained by another process" in out and "0 to run" in out
        # a worker that finds it locked (taken after the sweep looked) records it as locked, without a traceback
        payload = {"id": run.id, "config": to_dict(run.cfg), "state_root": str(store.root), "attempt": 1}
        with pytest.raises(RunLocked, match=f"pid {pid} on "):
            execute_run(payload)
        assert store.read(run.id)["state"] == "locked" and f"pid {pid}" in store.read(run.id)["error"]
        log = store.log_path(run.id).read_text()
        assert "[locked]" in log and "Traceback" not in log
    assert sorted(p.name for p in run.path.iterdir()) == [".lock"]  # nothing of the run was written
    assert observe(run, store).state == "pending"  # the holder ended: the run is the sweep's to run again
    events: list[tuple[str, str]] = []
    outcomes = run_local([run], store, workers=1, retries=2, target=_locked_worker,
                         progress=lambda r, state, detail="": events.append((state, detail)))
    assert [e[0] for e in events] == ["running", "locked"] and outcomes[run.id].state == "locked"  # no retries


@pytest.fixture(scope="module")
def killed_then_rerun(tmp_path_factory):
    """A 3-run sweep with one worker, SIGKILLed once its first run completed; then rerun with two workers."""
    out = tmp_path_factory.mktemp("killed")
    grid = ["sweep", "--tasks", "window-close", "--methods", "task-only", "--seeds", "0-2", *SHORT, "--out", str(out)]
    proc = harness(*grid, "--workers", "1")
    deadline = time.time() + 400
    while not list(out.glob("cw10/*/*/seed*/summary.json")):
        assert proc.poll() is None, proc.stdout.read()
        assert time.time() < deadline, "the first run did not complete in time"
        time.sleep(0.3)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    store = StateStore.for_out(out)
    pids = [store.read(i).get("pid") for i in store.ids()]
    deadline = time.time() + 20
    while any(p and _alive(p) for p in pids) and time.time() < deadline:  # workers die with the sweep
        time.sleep(0.2)
    orphans = [p for p in pids if p and _alive(p)]
    status = subprocess.run([sys.executable, "-m", "harness.cli", *grid, "--status"], capture_output=True,
                            text=True, cwd=ROOT)
    completed = {p.parent.name for p in out.glob("cw10/*/*/seed*/summary.json")}
    rerun = subprocess.run([sys.executable, "-m", "harness.cli", *grid, "--workers", "2"], capture_output=True,
                           text=True, cwd=ROOT, timeout=500)
    return {"out": out, "orphans": orphans, "status": status.stdout, "completed": completed, "rerun": rerun,
            "store": store}


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as f:  # a zombie is dead
        return f.read().split(")")[-1].split()[0] != "Z"


@pytest.mark.slow
def test_killed_sweep_rerun_skips_complete_runs_and_finishes_the_rest(killed_then_rerun):
    k = killed_then_rerun
    assert not k["orphans"], "workers outlived the killed sweep"
    assert len(k["completed"]) >= 1
    assert "complete" in k["status"] and ("interrupted" in k["status"] or "pending" in k["status"])
    rerun = k["rerun"]
    assert rerun.returncode == 0, rerun.stdout + rerun.stderr
    assert f"{len(k['completed'])} complete (skipped)" in rerun.stdout
    assert "3 runs: 3 complete" in rerun.stdout
    assert len(list(k["out"].glob("cw10/window-close/task-only/seed*/summary.json"))) == 3
    for seed in k["completed"]:  # the skipped run was not trained again
        assert f"task-only/{seed}  running" not in rerun.stdout


def test_local_backend_runs_two_runs_at_once_on_separate_cores(killed_then_rerun):
    store: StateStore = killed_then_rerun["store"]
    states = [store.read(i) for i in store.ids()]
    rerun = [s for s in states if s.get("driver_pid") and s.get("started") and s["state"] == "complete"
             and s["started"] > min(x["started"] for x in states if x.get("started"))]
    rerun.sort(key=lambda s: s["started"])
    a, b = rerun[-2], rerun[-1]
    assert a["pid"] != b["pid"]
    assert b["started"] < a["ended"] and a["started"] < b["ended"], (a, b)  # the intervals overlap
    if len(os.sched_getaffinity(0)) >= 2:
        assert a["cores"] != b["cores"] and len(a["cores"]) == len(b["cores"]) == 1


# ------------------------------------------------------------------------------ Ray backend


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_ray_backend_runs_a_sweep_on_a_real_local_cluster(tmp_path):
    pytest.importorskip("ray", reason="Ray is not installed (pip install 'mvr-harness[ray]')")
    ray_bin = Path(sys.executable).parent / "ray"
    if not ray_bin.is_file():
        ray_bin = Path(shutil.which("ray") or ray_bin)
    temp = tempfile.mkdtemp(prefix="ray", dir="/tmp")  # short: Ray's socket paths have a length limit
    env = {"RAY_AUTH_MODE": "disabled", "RAY_USAGE_STATS_ENABLED": "0"}  # a loopback-only test cluster
    port = _free_port()
    log = open(tmp_path / "ray-head.log", "w")
    head = subprocess.Popen([str(ray_bin), "start", "--head", f"--port={port}", "--node-ip-address=127.0.0.1",
                             "--num-cpus=2", "--num-gpus=0", f"--temp-dir={temp}", "--include-dashboard=false",
                             "--disable-usage-stats", "--object-store-memory=100000000",
                             f"--ray-client-server-port={_free_port()}",
                             f"--dashboard-agent-listen-port={_free_port()}", "--block"],
                            stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
                            env={**os.environ, **env})
    try:
        deadline = time.time() + 180
        while "Ray runtime started" not in (tmp_path / "ray-head.log").read_text():
            assert head.poll() is None, (tmp_path / "ray-head.log").read_text()
            assert time.time() < deadline, "the Ray head did not start"
            time.sleep(0.5)
        spec = tmp_path / "grid.toml"
        spec.write_text("""
[[block]]            # fails: the sparse variant needs a success flag, which humanoid tasks lack
tasks = ["stand"]
methods = ["task-only"]
variants = ["sparse"]
[[block]]
tasks = ["window-close"]
methods = ["task-only"]
seeds = "0-1"
""")
        out = tmp_path / "runs"
        proc = harness("sweep", "--spec", str(spec), *SHORT, "--out", str(out), "--backend", "ray",
                       "--address", f"127.0.0.1:{port}", "--retries", "1", env=env)
        stdout, _ = proc.communicate(timeout=600)
        assert proc.returncode == 1, stdout  # one run failed
        assert "3 runs: 2 complete, 1 failed" in stdout, stdout
        assert ("retry: attempt 1/2 failed: ValueError: variant 'sparse' trains on the sparse task reward and needs "
                "a task with a success flag") in stdout
        assert "1 run(s) failed:" in stdout and "humanoid/stand/task-only/sparse/seed0" in stdout
        assert len(list(out.glob("cw10/window-close/task-only/seed*/summary.json"))) == 2
        store = StateStore.for_out(out)
        states = {store.read(i)["run"]: store.read(i) for i in store.ids()}
        assert states["humanoid/stand/task-only/sparse/seed0"]["attempt"] == 2
        good = [s for r, s in states.items() if r.startswith("cw10")]
        assert all(s["backend"] == "ray" and s["state"] == "complete" for s in good)
        assert good[0]["pid"] != good[1]["pid"]  # each run in its own Ray worker process
    finally:
        head.terminate()
        try:
            head.wait(60)
        except subprocess.TimeoutExpired:
            os.killpg(head.pid, signal.SIGKILL)
            head.wait()
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(head.pid, signal.SIGKILL)  # anything of that cluster still running
        log.close()
        shutil.rmtree(temp, ignore_errors=True)



def test_the_oracle_grid_fixes_its_vlm_and_labels_only_the_null_arm():
    runs = expand(SweepSpec(blocks=GRIDS["oracle"].blocks, block_sets=tuple(dict(b.sets) for b in
                                                                             GRIDS["oracle"].blocks)))
    arms = {}
    for r in runs:
        c = r.cfg
        arms.setdefault((c.method, c.variant, c.label), set()).add((c.task, c.seed))
        if c.method == "mvr":
            assert (c.vlm.backbone, c.synthetic.bias, c.synthetic.noise) == ("synthetic", "az000=0.3", 0.05)
            assert c.synthetic.progress == ("null" if c.label else "task")
        else:
            assert c.vlm.backbone is None
    assert set(arms) == {("task-only", "sparse", None), ("mvr", "sparse", None), ("mvr", "sparse", "vlm=null"),
                         ("mvr", "no-reg-sparse", None)}
    assert all(len(v) == 6 for v in arms.values())


def test_the_simba_grid_runs_simba_and_simba_mvr_on_the_four_humanoid_tasks_in_their_own_directories():
    runs = expand(SweepSpec(blocks=GRIDS["simba"].blocks))
    got = sorted((r.cfg.suite, r.cfg.task, r.cfg.method, r.cfg.seed) for r in runs)
    assert got == sorted(("humanoid", t, m, s) for t in ("stand", "run", "slide", "sit_hard")
                         for m in ("task-only", "mvr") for s in (0, 1, 2))
    preset = resolve_config({"agent.name": "simba-sac"}).agent
    for r in runs:
        assert r.cfg.agent == preset and r.cfg.variant is None and r.cfg.label == "agent=simba-sac"
        assert r.cfg.steps == 10_000_000 and r.path.parent.name == "default+agent=simba-sac"
    main = {r.path for r in expand(SweepSpec(blocks=GRIDS["main"].blocks), check_methods=False)}
    assert not main & {r.path for r in runs}  # never the paper's TQC runs' directories
    assert GRIDS["simba"].source == "tab:simba_followup"
