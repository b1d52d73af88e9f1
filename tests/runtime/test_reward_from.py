"""``reward_from``: a reward fitted on the probe set (``harness probe --save-reward``) kept from step 0, with no
refit, no filming and no relabel (the oracle ladder's frozen arm); clear errors for a missing or foreign file. And
the ladder's measurements: f and progress on evaluation states, how far each refit moves the reward."""

import csv

import numpy as np
import pytest

from core.config import ConfigError
from core.state_io import load_tree
from runtime.config import resolve_config
from runtime.runs import config_digest
from tests.harness.test_probe import SMALL

MVR = {"mvr.min_updates": 0, "mvr.max_epochs": 3, "mvr.hidden": 32, "mvr.embed_dim": 16,
       "mvr.pairs_per_epoch": 256, "mvr.batch_pairs": 32, "mvr.min_segments": 4}
RUN = {"method": "mvr", "variant": "sparse", "vlm.backbone": "synthetic", "steps": 1024, "env.n_envs": 2,
       "agent.learning_starts": 200, "eval.every": 512, "eval.episodes": 1, "agent.batch_size": 32,
       "agent.net_arch": "32,32", "agent.buffer_size": 5000, "agent.gradient_steps": 1, "log.progress": False,
       "log.tensorboard": False, "mvr.update_every": 300, **MVR}


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    from harness.probe.run import probe

    root = tmp_path_factory.mktemp("reward")
    probe(tasks=["window-close"], method="mvr", backbone="synthetic", recipe=SMALL, cache=root / "cache", workers=1,
          sets={"variant": "sparse", **MVR}, save_reward=root / "rewards", log=lambda *_: None)
    return root / "rewards" / "cw10" / "window-close"


def test_a_missing_file_or_task_only_is_a_clear_error(tmp_path):
    from runtime.runs import RunDirError
    from runtime.training import train

    cfg = resolve_config({**RUN, "reward_from": str(tmp_path / "nowhere"), "out": str(tmp_path / "runs")})
    with pytest.raises(RunDirError, match=r"reward_from='.*nowhere' does not exist; write one with harness probe "
                                          r"--method mvr --save-reward DIR"):
        train(cfg, log=lambda *_: None)
    assert not (tmp_path / "runs").exists() or not any((tmp_path / "runs").rglob("config.json"))  # nothing left
    with pytest.raises(ConfigError, match="method 'task-only' has no learned reward"):
        resolve_config({"reward_from": str(tmp_path)})


def test_reward_from_at_its_default_leaves_run_ids_unchanged():
    from runtime.config import to_dict
    from runtime.runs.identity import identity

    cfg = resolve_config(RUN)
    assert cfg.reward_from == "" and "reward_from" not in identity(to_dict(cfg))


def test_a_frozen_run_keeps_the_saved_reward_from_step_0(saved, tmp_path):
    from runtime.training import train

    assert saved.with_suffix(".json").is_file() and saved.with_suffix(".npz").is_file()
    frozen = resolve_config({**RUN, "reward_from": str(saved), "out": str(tmp_path / "frozen")})
    assert config_digest(frozen) != config_digest(resolve_config(RUN))
    result = train(frozen, log=lambda *_: None)
    assert result.no_op is None
    updates = result.path / "updates.csv"
    assert not updates.exists() or not list(csv.DictReader(updates.open()))  # never refitted
    with open(result.path / "eval.csv") as f:
        rows = list(csv.DictReader(f))
    assert [int(r["step"]) for r in rows] == [512, 1024] and all(float(r["r_vlm_mean"]) != 0 for r in rows)
    # the eval rows measure f and the oracle's progress on the agent's own evaluation states
    assert all(0 <= float(r["progress_mean"]) <= 1 and r["f_mean"] and -1 <= float(r["corr_f_progress"]) <= 1
               for r in rows)
    # the run's final method is the saved one: the same f (never updated), nothing filmed into its dataset
    from harness.trained import load_trained

    trained = load_trained(result.path, log=lambda *_: None)
    try:
        state = load_tree(saved)
        probe_states = np.random.default_rng(0).normal(size=(64, trained.task.obs_dim)).astype(np.float32)
        from methods.mvr.method import MVR

        fresh = MVR(frozen, trained.task)
        fresh.load_state_dict(state)
        np.testing.assert_allclose(trained.method.reward(probe_states), fresh.reward(probe_states), rtol=1e-6)
    finally:
        trained.close()


def test_each_online_refit_says_how_far_it_moved_the_reward(tmp_path):
    """The online arm (what the frozen arm removes): every refit after the first measures, on the agent's recent
    states, the rank correlation of the new f and r_VLM with the previous ones, and w * r_VLM's level and spread."""
    from runtime.training import train
    from tests.runtime.test_resume import method_run

    values, _ = method_run("mvr")  # humanoid stand: episodes end early (falls), so refits come soon
    result = train(resolve_config({**values, "out": str(tmp_path)}), log=lambda *_: None)
    with open(result.path / "updates.csv") as f:
        fits = [r for r in csv.DictReader(f) if r.get("fit_s")]
    assert len(fits) >= 2
    assert not fits[0]["f_rank_corr_prev"] and float(fits[0]["recent_states"]) > 0  # nothing to compare with yet
    for r in fits[1:]:
        assert -1 <= float(r["f_rank_corr_prev"]) <= 1 and -1 <= float(r["r_vlm_rank_corr_prev"]) <= 1
        assert float(r["recent_w_r_vlm_sd"]) >= 0 and float(r["recent_w_r_vlm_mean"]) <= 0  # eq. (9): <= 0


def test_a_file_of_another_config_is_one_line(saved, tmp_path):
    from runtime.runs import RunDirError
    from runtime.training import train

    other = resolve_config({**RUN, "mvr.hidden": 64, "reward_from": str(saved), "out": str(tmp_path)})
    with pytest.raises(RunDirError, match=r"is not a saved mvr reward of this config .*--save-reward DIR"):
        train(other, log=lambda *_: None)


def test_signals_on_states_measure_progress_and_each_state_signal():
    from methods.base import StateSignal
    from runtime.evaluation import signals_on_states

    class Fake:
        def state_signals(self, states):
            return [StateSignal("f", "relevance", -states[:, 0])]

    states = np.arange(12, dtype=np.float32).reshape(6, 2)
    out = signals_on_states(states, lambda s: s[..., 0] / 10.0, Fake())
    assert out == pytest.approx({"progress_mean": 0.5, "f_mean": -5.0, "corr_f_progress": -1.0})
    assert signals_on_states(states, lambda s: s[..., 1] * 0 + 0.25) == {"progress_mean": 0.25}
