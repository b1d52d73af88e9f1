"""A method defined only in the tests registers, trains, checkpoints and resumes; eq. (8) online equals relabeled.

The toy method (tests/conftest.py) is the whole extension surface of a new method: a config section with a
``SECTION``, a `RewardMethod` subclass and one ``METHODS.register`` call. Nothing in the runtime knows its name.
"""

from __future__ import annotations

import csv
from typing import Any

import numpy as np
import pytest

from core.config import ConfigError
from methods import METHODS
from methods.base import RewardMethod, RewardShape
from runtime.config import resolve_config
from runtime.runs import RunDir, run_dir
from runtime.session import TrainingSession
from runtime.shaping import shaped_reward
from runtime.training import train
from tasks import get_task
from tests.conftest import train_killed_then_resumed

TINY = {"method": "toy", "suite": "humanoid", "task": "stand", "env.n_envs": 2, "steps": 608, "eval.every": 304,
        "checkpoint.every": 304, "agent.learning_starts": 200, "agent.batch_size": 32, "agent.net_arch": "32,32",
        "agent.gradient_steps": 1, "agent.buffer_size": 20000, "eval.episodes": 1, "log.progress": False,
        "log.tensorboard": False}


def test_a_registered_toy_method_owns_its_config_section(toy):
    cfg = resolve_config({"method": "toy", "toy.weight": "0.25", "variant": "double"})
    assert cfg.method_config is cfg.toy and cfg.toy.weight == 0.25 and toy.section == "toy"
    with pytest.raises(ConfigError, match=r"toy.task_scale must be in \[0.0, 1.0\], got 2.0"):
        resolve_config({"method": "toy", "toy.task_scale": "2"})
    with pytest.raises(KeyError, match="valid variants of method 'toy': double"):
        resolve_config({"method": "toy", "variant": "triple"})
    with pytest.raises(ConfigError, match="belongs to method 'toy'"):
        resolve_config({"method": "task-only", "toy.weight": "1"})


def test_online_shaped_rewards_equal_relabeled_rewards(toy, tmp_path):
    """The stored reward of every transition is eq. (8) of its parts, online and after a relabel, bit for bit."""
    cfg = resolve_config({**TINY, "toy.update_every": 10**6, "steps": 400, "out": str(tmp_path)})
    spec = get_task("humanoid", "stand")
    run = RunDir(run_dir(cfg))
    run.create(cfg, spec)
    run.write_eval([])
    session = TrainingSession(cfg, spec, run)
    session.learn()
    buf, m = session.buffer, session.method
    n = buf.pos
    assert n == 200 and np.count_nonzero(buf.bonus[:n]) >= 2  # a few episodes ended with a bonus
    online = buf.rewards[:n].copy()
    obs = buf.observations[:n].reshape(n * 2, -1)
    by_hand = shaped_reward(buf.task_rewards[:n].reshape(-1), m.reward(obs), 0.5, 0.5, buf.bonus[:n].reshape(-1))
    np.testing.assert_array_equal(online.reshape(-1), by_hand)
    assert buf.relabel(session.shaping.relabel_reward) == 400
    np.testing.assert_array_equal(buf.rewards[:n], online)


def _rows(path):
    with open(path / "eval.csv") as f:
        return [{k: v for k, v in row.items() if k != "wall_s"} for row in csv.DictReader(f)]


def test_a_toy_method_trains_checkpoints_and_resumes_identically(toy, tmp_path, monkeypatch):
    whole = train(resolve_config({**TINY, "out": str(tmp_path / "a")}), log=lambda *_: None)
    assert whole.status == "complete" and whole.steps == 608

    resumed = train_killed_then_resumed(resolve_config({**TINY, "out": str(tmp_path / "b")}), monkeypatch)
    assert resumed.status == "resumed"
    assert _rows(whole.path) == _rows(resumed.path) and len(_rows(whole.path)) == 2
    with open(whole.path / "updates.csv") as f:
        gains = [float(r["gain"]) for r in csv.DictReader(f)]
    assert gains == [2.0, 3.0, 4.0]  # updates at 200, 400, 600: each relabels the buffer
    with np.load(whole.path / "checkpoint" / "buffer.npz") as x, \
            np.load(resumed.path / "checkpoint" / "buffer.npz") as y:
        for k in ("observations", "rewards", "task_rewards", "bonus"):
            np.testing.assert_array_equal(x[k], y[k])


class _ScaledSparse(RewardMethod):
    """No per-step reward (its reward() must never be asked while training); variant ``hard``: the sparse reward."""

    @classmethod
    def declared_shape(cls, cfg: Any, task: Any) -> RewardShape:
        return RewardShape(task_reward_scale=0.5, sparse_task_reward=cfg.variant == "hard")

    def reward(self, states: np.ndarray) -> np.ndarray:
        raise AssertionError("shape.per_step is False: the runtime must not ask for r_VLM")


@pytest.mark.parametrize("variant", [None, "hard"])
def test_the_declared_shape_alone_decides_the_stored_reward(tmp_path, variant):
    """The task-reward scale applies without any r_VLM, and the sparse reward is the shape's field (not a name)."""
    METHODS.register("toy-shape", _ScaledSparse, variants=("hard",), title="Shape")
    try:
        cfg = resolve_config({**TINY, "method": "toy-shape", "variant": variant, "suite": "cw10",
                              "task": "window-close", "steps": 200, "agent.learning_starts": 10**6,
                              "out": str(tmp_path)})
        spec = get_task("cw10", "window-close")
        run = RunDir(run_dir(cfg))
        run.create(cfg, spec)
        run.write_eval([])
        session = TrainingSession(cfg, spec, run)
        session.learn()
    finally:
        METHODS.unregister("toy-shape")
    buf, n = session.buffer, session.buffer.pos
    task = buf.task_rewards[:n]
    np.testing.assert_array_equal(buf.rewards[:n], 0.5 * task)
    if variant == "hard":  # the success flag
        np.testing.assert_array_equal(task, buf.successes[:n])
    else:  # MetaWorld's dense reward: positive
        assert (task > 0).all()
