"""runtime.run_parts: the one builder of a run's parts, for training, resume and every loaded run; the checkpoint's
file names in the run-directory format."""

from __future__ import annotations

import ast
from pathlib import Path

from runtime.config import resolve_config
from runtime.run_parts import build_run_parts
from tasks import get_task

ROOT = Path(__file__).resolve().parents[2]


def _cfg(tmp_path: Path, **values: object):
    return resolve_config({"suite": "cw10", "task": "window-close", "method": "task-only", "steps": 1000,
                           "out": str(tmp_path), "env.n_envs": 4, "agent.net_arch": [16, 16],
                           "agent.buffer_size": 5000, "agent.batch_size": 32, **values})


def test_a_training_run_and_a_loaded_run_differ_only_where_loading_needs_less(tmp_path):
    cfg = _cfg(tmp_path)
    task = get_task(cfg.suite, cfg.task).configured(cfg.suite_config)
    train = build_run_parts(cfg, task)
    load = build_run_parts(cfg, task, loading=True, record_physics=True)
    try:
        assert len(train.vec.envs) == 4 and len(load.vec.envs) == 1  # a loaded run's env only gives the spaces
        # SB3's buffer holds buffer_size // n_envs steps of n_envs transitions; a loaded run's: max(batch, 16)
        assert (train.agent.replay_buffer.buffer_size, load.agent.replay_buffer.buffer_size) == (5000 // 4, 32)
        assert (train.eval_env.record_physics, load.eval_env.record_physics) == (False, True)
        # the same evaluation protocol: the eval env seeded seed + eval.seed_offset, snapshotted as built
        import numpy as np

        first = [p.eval_env.restore(p.eval_initial) for p in (train, load)]
        assert np.array_equal(*first) and np.array_equal(train.eval_env.reset()[0], load.eval_env.reset()[0])
        assert train.model is task.handles(train.vec.envs[0])[0]
        assert load.model is not task.handles(load.eval_env)[0]  # a loaded run renders on a copy
        # the same policy networks: a checkpoint of one loads into the other
        import jax

        shapes = [[x.shape for x in jax.tree_util.tree_leaves(p.agent.policy.actor_state.params)]
                  for p in (train, load)]
        assert shapes[0] == shapes[1] and shapes[0]
    finally:
        train.close()
        load.close()


def _calls(path: Path, name: str) -> list[int]:
    tree = ast.parse(path.read_text(), str(path))
    return [n.lineno for n in ast.walk(tree) if isinstance(n, ast.Call)
            and getattr(n.func, "attr", getattr(n.func, "id", None)) == name]


def test_only_the_run_builder_assembles_a_run():
    """TrainingSession and harness.trained build through runtime.run_parts: no other command or runtime module
    builds a run's method or agent itself (the relay agent and the doctor's speed check build bare agents)."""
    allowed = {"runtime/run_parts.py", "runtime/agents/build.py", "runtime/agents/relay.py",
               "harness/doctor/builds.py", "harness/probe/run.py"}  # the probe scores a method, trains nothing
    found = {}
    for folder in ("runtime", "harness", "methods"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            rel = str(path.relative_to(ROOT))
            hits = _calls(path, "build_agent") + _calls(path, "build_method")
            if hits and rel not in allowed:
                found[rel] = hits
    assert found == {}


def test_checkpoint_file_names_live_with_the_run_directory_format():
    from core import run_format

    names = {v for k, v in vars(run_format).items() if k.startswith("CHECKPOINT_") and isinstance(v, str)}
    assert {"agent.bin", "method", "envs.npz", "buffer.npz", "relay.bin", "state.json"} <= names
    spelled = []
    for folder in ("runtime", "harness", "reports", "methods"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            text = path.read_text()
            spelled += [f"{path.relative_to(ROOT)}: {n}" for n in ('"agent.bin"', '"envs.npz"', '"buffer.npz"',
                                                                   '"relay.bin"', '"state.json"') if n in text]
    assert spelled == []
