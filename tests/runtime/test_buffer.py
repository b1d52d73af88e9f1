"""ShapedReplayBuffer: r_task kept beside the reward; relabel equals recomputing rewards from scratch."""

import numpy as np
from gymnasium import spaces

from runtime.agents import ShapedReplayBuffer
from runtime.shaping import shaped_reward


def _filled(size=160, n_envs=4, steps=55, seed=0):
    obs_space = spaces.Box(-np.inf, np.inf, (6,), np.float64)
    act_space = spaces.Box(-1, 1, (2,), np.float32)
    buf = ShapedReplayBuffer(size, obs_space, act_space, n_envs=n_envs, seed=seed)
    rng = np.random.default_rng(seed)
    log = []
    for _ in range(steps):
        obs = rng.normal(size=(n_envs, 6))
        r_task = rng.normal(size=n_envs).astype(np.float32)
        shaped = r_task + 5.0
        buf.stage_parts(r_task, None)
        buf.add(obs, obs + 1, rng.uniform(-1, 1, (n_envs, 2)), shaped, np.zeros(n_envs), [{}] * n_envs)
        log.append((obs.astype(np.float32), r_task))
    return buf, log


def r_vlm(obs):
    return np.tanh(obs[:, 0]) - 0.5 * obs[:, 1] ** 2


def eq8(r, weight):
    """The relabel reward of eq. (8) with r_VLM = ``r`` and weight ``weight``."""
    return lambda obs, r_task, bonus: shaped_reward(r_task, np.asarray(r(obs), np.float32), weight, 1.0, bonus)


def test_relabel_equals_fresh_computation_and_leaves_r_task():
    buf, log = _filled(size=160, steps=55)  # 160 transitions = 40 rows of 4 envs: wrapped around
    assert buf.full and buf.n_stored == 40 * 4
    task_before = buf.task_rewards.copy()
    n = buf.relabel(eq8(r_vlm, 0.1))
    assert n == 160
    np.testing.assert_array_equal(buf.task_rewards, task_before)
    # the slot for step k lives at row k % 40: check every surviving transition from the log
    for k in range(15, 55):
        obs, r_task = log[k]
        row = k % 40
        np.testing.assert_allclose(buf.observations[row], obs)
        np.testing.assert_allclose(buf.task_rewards[row], r_task)
        np.testing.assert_allclose(buf.rewards[row], r_task + 0.1 * r_vlm(obs).astype(np.float32), rtol=1e-6)


def test_relabel_twice_does_not_accumulate():
    buf, _ = _filled(steps=10)
    buf.relabel(eq8(r_vlm, 0.5))
    first = buf.rewards[:10].copy()
    buf.relabel(eq8(r_vlm, 0.5))
    np.testing.assert_array_equal(buf.rewards[:10], first)
    buf.relabel(eq8(lambda o: np.zeros(len(o)), 0.5))
    np.testing.assert_array_equal(buf.rewards[:10], buf.task_rewards[:10])


def test_state_arrays_round_trip_and_sampling_is_seeded():
    buf, _ = _filled(steps=30)
    other, _ = _filled(steps=1, seed=1)
    other.load_state_arrays(buf.state_arrays())
    for name in ("observations", "next_observations", "actions", "rewards", "task_rewards", "dones"):
        np.testing.assert_array_equal(getattr(other, name), getattr(buf, name))
    assert (other.pos, other.full) == (buf.pos, buf.full)
    other.rng = np.random.default_rng(7)
    buf.rng = np.random.default_rng(7)
    a, b = buf.sample(16), other.sample(16)
    np.testing.assert_array_equal(a.observations.numpy(), b.observations.numpy())
    np.testing.assert_array_equal(a.rewards.numpy(), b.rewards.numpy())
