"""The oracle-progress method: w * progress(s) of the task's ground truth, as a declared per-step shape."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from core.config import ConfigError
from methods.base import RewardShape
from runtime.config import resolve_config
from runtime.run_parts import build_method
from runtime.shaping import Shaping
from tasks import get_task
from tasks.metaworld.progress import oracle_progress


def test_the_reward_is_the_tasks_progress_and_eq8_adds_it_at_the_weight():
    spec = get_task("cw10", "window-close")
    m = build_method(resolve_config({"method": "oracle", "variant": "sparse", "oracle.weight": 1.0, "steps": 100}),
                     spec)
    assert m.shape == RewardShape(weight=1.0, per_step=True, sparse_task_reward=True) and m.filming is None
    states = np.random.default_rng(0).normal(0, 0.3, (16, 39)).astype(np.float32)
    want = oracle_progress("window-close", states)
    np.testing.assert_allclose(m.reward(states), want, rtol=1e-6)
    r_task = np.zeros(16, np.float32)  # the sparse reward before success
    np.testing.assert_allclose(Shaping(m).online(r_task, m.reward(states), None), want, rtol=1e-6)
    dense = build_method(resolve_config({"method": "oracle", "steps": 100}), spec)
    assert dense.shape == RewardShape(weight=0.1, per_step=True)  # MVR's default weight, the dense task reward


def test_a_task_without_ground_truth_progress_is_refused_by_name():
    spec = replace(get_task("cw10", "push"), progress=None)
    with pytest.raises(ConfigError, match="method 'oracle' needs a task with a ground-truth progress.*cw10/push"):
        build_method(resolve_config({"method": "oracle", "steps": 100}), spec)
