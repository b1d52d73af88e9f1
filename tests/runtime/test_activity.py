"""A VLM method that never acted says so: the counters, the reasons, and the 1,504-step MVR run of issue #34."""

import json
from dataclasses import dataclass, field

import numpy as np
import pytest

from methods.base import Filming, RewardShape
from runtime.activity import Activity, acts_on_reward, no_op_reason


@dataclass
class FakeMethod:
    name: str = "mvr"
    filming: Filming | None = field(default_factory=lambda: Filming("synthetic", ("az000",)))
    shape: RewardShape = RewardShape(weight=0.1, per_step=True)


RUN = {"steps": 1504, "episodes": 0, "n_envs": 8, "episode_steps": 500}


def test_a_filming_method_with_no_finished_episode_never_filmed():
    reason = no_op_reason(FakeMethod(), Activity(), **RUN)
    assert reason == ("mvr never filmed an episode: no training episode finished in 1504 steps (8 envs of episodes "
                      "up to 500 steps: the first ends near step 4000); train for more steps or with fewer envs "
                      "(env.n_envs)")


def test_finished_episodes_none_filmed():
    assert no_op_reason(FakeMethod(), Activity(), **{**RUN, "episodes": 3}) == (
        "mvr never filmed an episode: 3 training episodes finished, it asked to film none")


def test_skipped_updates_name_their_reason_and_the_data():
    act = Activity(filmed=2, segments=6)
    act.on_update(2000, False, {"dataset_size": 6.0, "skipped_too_few_segments": 1.0})
    act.on_update(4000, False, {"dataset_size": 6.0, "skipped_too_few_segments": 1.0})
    assert act.updates == 2 and act.changes == 0 and act.last_skip == "too few segments"
    assert no_op_reason(FakeMethod(), act, **{**RUN, "steps": 6000, "episodes": 2}) == (
        "mvr never changed the reward: its 2 update(s) skipped (too few segments: 6 segments from 2 filmed "
        "episodes); the run trained as task-only")


def test_a_change_at_the_last_step_reaches_no_training():
    act = Activity(filmed=8, segments=56)
    act.on_update(4000, True, {})
    reason = no_op_reason(FakeMethod(), act, **{**RUN, "steps": 4000, "episodes": 8})
    assert reason is not None and "first change came at the run's last step (4000)" in reason
    act2 = Activity(filmed=8, segments=56)
    act2.on_update(2000, True, {})
    assert no_op_reason(FakeMethod(), act2, **{**RUN, "steps": 4000, "episodes": 8}) is None


def test_a_reward_term_that_reached_the_agent_is_not_a_no_op():
    act = Activity(filmed=1, segments=3)
    act.on_step(np.zeros(4, np.float32), None)
    assert act.acted_steps == 0
    act.on_step(np.array([0, 0, 0.01, 0], np.float32), None)
    act.on_step(None, np.array([0, 0.5], np.float32))  # RoboCLIP's episode bonus
    assert act.acted_steps == 2
    assert no_op_reason(FakeMethod(), act, **{**RUN, "episodes": 1}) is None


def test_task_only_and_unknown_counters_give_no_verdict():
    task_only = FakeMethod(name="task-only", filming=None, shape=RewardShape())
    assert not acts_on_reward(task_only) and no_op_reason(task_only, Activity(), **RUN) is None
    assert acts_on_reward(FakeMethod(filming=None))  # the oracle: per-step reward, no filming
    assert no_op_reason(FakeMethod(), Activity.from_state(None), **RUN) is None  # an older checkpoint's run
    act = Activity(filmed=3, segments=9, updates=1, changes=1, first_change_step=10, acted_steps=7)
    assert Activity.from_state(json.loads(json.dumps(act.state_dict()))) == act


@pytest.mark.slow
def test_the_1504_step_mvr_run_says_it_never_filmed(tmp_path, capsys):
    """Issue #34's run: 8 envs of 500-step episodes, 1,504 steps: no episode finishes, so MVR films nothing."""
    from harness.cli import main
    from harness.show import show

    rc = main(["run", "--method", "mvr", "--backbone", "synthetic", "--suite", "cw10", "--task", "window-close",
               "--steps", "1504", "--out", str(tmp_path), "--set", "env.n_envs=8",
               "--set", "agent.learning_starts=5000",
               "--set", "eval.every=1504", "--set", "eval.episodes=1", "--set", "log.progress=false",
               "--set", "log.tensorboard=false"])
    out = capsys.readouterr().out
    assert rc == 0, out
    line = next(s for s in out.splitlines() if s.startswith("[no-op]"))
    assert "mvr never filmed an episode: no training episode finished in 1504 steps" in line
    run = tmp_path / "cw10/window-close/mvr/seed0"
    summary = json.loads((run / "summary.json").read_text())
    assert summary["no_op"].startswith("mvr never filmed an episode") and summary["method_diagnostics"]["updates"] == 0
    assert "no-op      mvr never filmed an episode" in show(run)
    assert "VLM reward never acted" in show(tmp_path)
