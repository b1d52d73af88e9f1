"""The CW10 oracle: its distance is MetaWorld's own success distance, its progress a hand-checked formula."""

from __future__ import annotations

import numpy as np
import pytest

from tasks import get_task
from tasks.metaworld.cw10 import CW10_PROMPTS, make_cw10_env
from tasks.metaworld.progress import ORACLES, oracle_progress, success_distance


def test_every_cw10_task_has_an_oracle() -> None:
    assert set(ORACLES) == set(CW10_PROMPTS)


@pytest.mark.parametrize("task", list(CW10_PROMPTS))
def test_the_oracle_distance_is_metaworlds_success_distance(task: str) -> None:
    env = make_cw10_env(task, 3)
    rng = np.random.default_rng(3)
    env.reset()
    for _ in range(60):
        obs, _, _, _, info = env.step(rng.uniform(-1, 1, 4))
        if task == "hammer":  # hammer's info has no distance: success is the nail's slide joint beyond 0.09 m
            ref = 0.1 - float(env.unwrapped.data.joint("NailSlideJoint").qpos[0])
        else:
            ref = info["obj_to_target"]
        assert success_distance(task, obs) == pytest.approx(ref, abs=1e-9)
        if task not in ("hammer", "stick-pull"):  # success is the distance within the radius (nothing else)
            assert bool(info["success"]) == bool(success_distance(task, obs) <= ORACLES[task].radius)
    assert get_task("cw10", task).progress(obs[None]).shape == (1,)  # the TaskSpec's progress is the oracle


def test_progress_by_hand() -> None:
    obs = np.zeros(39)
    obs[0:3] = (0.3, 0.0, 0.0)  # hand 0.3 m from the handle at the origin
    obs[36:39] = (-0.13, 0.5, 0.7)  # window-close measures x only: d = 0.13
    o = ORACLES["window-close"]
    goal = (o.d0 - 0.13) / (o.d0 - o.radius)  # (0.21 - 0.13) / (0.21 - 0.05) = 0.5
    assert goal == pytest.approx(0.5)
    assert oracle_progress("window-close", obs) == pytest.approx(0.25 * (1 - np.tanh(1.0)) + 0.75 * 0.5)
    obs[36] = 0.04  # inside the success radius: the goal term is 1
    obs[0:3] = obs[4:7]
    assert oracle_progress("window-close", obs) == pytest.approx(1.0)
    obs[36] = 0.5  # farther than at reset: the goal term clips at 0
    assert oracle_progress("window-close", obs) == pytest.approx(0.25)
    batch = np.stack([obs, obs])
    assert oracle_progress("window-close", batch).shape == (2,)
    with pytest.raises(KeyError, match="no oracle for cw10 task 'nope'"):
        from tasks.metaworld.progress import task_progress

        task_progress("nope")
