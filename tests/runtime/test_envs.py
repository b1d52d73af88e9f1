"""TrackedEnv: episode records for methods, and snapshots that restore an env exactly mid-episode."""

import numpy as np
import pytest

import tasks
from runtime.envs import SuccessReward, TrackedEnv


def _drive(env, actions):
    out = []
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append((obs.copy(), r))
        if term or trunc:
            obs, _ = env.reset()
    return out


@pytest.mark.parametrize("key", ["cw10/push", "humanoid/sit_hard", "humanoid/balance_hard"])
def test_snapshot_restore_continues_identically(key):
    spec = tasks.TASKS.get(key)
    rng = np.random.default_rng(3)
    acts = rng.uniform(-1, 1, (120, spec.action_dim)).astype(np.float32)
    env = TrackedEnv(spec.make_env(5), record_physics=True, handles=spec.handles)
    env.reset()
    _drive(env, acts[:40])  # humanoid episodes end early: snapshots cross resets
    snap = env.snapshot()
    expected = _drive(env, acts[40:])
    # a rebuilt env (same seed, as a resume builds it) whose generators have moved on elsewhere
    fresh = TrackedEnv(spec.make_env(5), record_physics=True, handles=spec.handles)
    for _ in range(3):
        fresh.reset()
        _drive(fresh, acts[:7])
    fresh.restore(snap)
    got = _drive(fresh, acts[40:])
    for (o1, r1), (o2, r2) in zip(expected, got, strict=True):
        np.testing.assert_array_equal(o1, o2)
        assert r1 == r2


def test_episode_record_aligns_observations_rewards_and_physics():
    spec = tasks.get_task("humanoid", "stand")
    env = TrackedEnv(spec.make_env(0), record_physics=True, handles=spec.handles)
    obs0, _ = env.reset()
    first_state = env._phys[0].copy()
    info, steps = {}, 0
    while "episode_record" not in info:
        _, _, _, _, info = env.step(np.zeros(19, np.float32))
        steps += 1
    rec = info["episode_record"]
    assert rec["observations"].shape == (steps, 51) and rec["task_rewards"].shape == (steps,)
    assert rec["physics"].shape[0] == steps
    np.testing.assert_allclose(rec["observations"][0], obs0.astype(np.float32))
    np.testing.assert_array_equal(rec["physics"][0], first_state)


def test_success_reward_replaces_the_dense_reward():
    spec = tasks.get_task("cw10", "window-close")
    env = SuccessReward(spec.make_env(0))
    env.reset()
    _, r, _, _, info = env.step(np.zeros(4, np.float32))
    assert r == float(info["success"]) and r in (0.0, 1.0)
