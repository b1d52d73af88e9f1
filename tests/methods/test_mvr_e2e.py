"""MVR end to end with the synthetic backbone: updates, relabeling, reference set, diagnostics, resume state."""

import numpy as np
import pytest

from core.state_io import load_tree, save_tree
from methods.mvr import MVR
from runtime.config import resolve_config
from runtime.runs import RunDir
from runtime.session import TrainingSession
from runtime.training import train
from tasks import get_task

TINY = {
    "method": "mvr", "vlm.backbone": "synthetic", "synthetic.bias": "az180=0.2", "env.n_envs": 2,
    "agent.learning_starts": 300, "agent.batch_size": 32, "agent.net_arch": "32,32", "agent.gradient_steps": 1,
    "agent.buffer_size": 20000, "eval.episodes": 1, "mvr.render_every": 1, "mvr.pairs_per_epoch": 256,
    "mvr.batch_pairs": 64, "mvr.max_epochs": 3, "mvr.min_segments": 8, "mvr.hidden": 64, "mvr.embed_dim": 32,
    "log.progress": False, "log.tensorboard": False,
}


@pytest.mark.parametrize("suite, task, steps, update_every, segment", [
    ("cw10", "window-close", 3008, 1000, 64),
    ("humanoid", "stand", 2400, 800, 16),  # humanoid episodes fall early: short segments
])
def test_mvr_run_updates_relabels_and_writes_diagnostics(tmp_path, suite, task, steps, update_every, segment):
    cfg = resolve_config({**TINY, "suite": suite, "task": task, "steps": steps, "mvr.update_every": update_every,
                          "mvr.segment_length": segment, "mvr.segment_stride": segment,
                          "eval.every": update_every, "checkpoint.every": update_every, "out": str(tmp_path)})
    result = train(cfg, log=lambda *_: None)
    run = RunDir(result.path)
    updates = [u for u in run.read_updates() if u.get("updates")]
    assert len(updates) >= 2, run.read_updates()
    assert run.read_updates()[-1]["step"] == steps  # the update due at the final step runs too
    assert all(u["relabeled"] > 0 for u in updates)
    assert updates[-1]["reference_size"] >= 1 and updates[-1]["dataset_size"] >= cfg.mvr.min_segments
    for key in ("train_matching", "train_reg", "val_pair_accuracy", "fresh_abs_r_vlm", "corr_f_return"):
        assert key in updates[-1], key
    rows = run.read_eval()
    assert rows[-1]["step"] == steps and "r_vlm_mean" in rows[-1]
    assert rows[-1]["r_vlm_mean"] <= 0  # log-sigmoid reward


@pytest.mark.slow
def test_relabeled_buffer_equals_fresh_reward_and_keeps_r_task(tmp_path):
    cfg = resolve_config({**TINY, "suite": "cw10", "task": "push", "steps": 2000, "mvr.update_every": 1000,
                          "eval.every": 1000, "checkpoint.every": 1000, "out": str(tmp_path)})
    spec = get_task("cw10", "push")
    run = RunDir(tmp_path / "r")
    run.create(cfg, spec)
    session = TrainingSession(cfg, spec, run)
    session.learn()
    method, buf = session.method, session.buffer
    assert method.updates >= 1
    rows = buf.pos
    obs = buf.observations[:rows].reshape(-1, spec.obs_dim)
    expected = buf.task_rewards[:rows].reshape(-1) + method.shape.weight * method.reward(obs)
    # transitions stored after the last relabel were shaped online with the same model: all must agree
    np.testing.assert_allclose(buf.rewards[:rows].reshape(-1), expected, rtol=1e-5, atol=1e-6)
    assert not np.allclose(buf.rewards[:rows], buf.task_rewards[:rows])


def test_method_state_survives_checkpoint_and_resume(tmp_path):
    cfg = resolve_config({**TINY, "suite": "cw10", "task": "push", "steps": 2000})
    spec = get_task("cw10", "push")
    a = MVR(cfg, spec)
    rng = np.random.default_rng(0)
    from methods.base import Episode, Segment

    segs = [Segment(states=rng.normal(size=(64, 39)).astype(np.float32), view=v, embedding=np.array([1.0, 0.0]),
                    score=float(rng.normal()), episode_index=i, start=0)
            for i, v in enumerate(["az000", "az090", "az180", "az270"] * 6)]
    ep = Episode(0, 0, np.zeros((64, 39), np.float32), np.ones(64, np.float32), np.zeros(64, np.float32))
    a.on_segments(ep, segs)
    a.update(cfg.mvr.update_every)
    save_tree(a.state_dict(), tmp_path / "m")
    b = MVR(cfg, spec)
    b.load_state_dict(load_tree(tmp_path / "m"))
    x = rng.normal(size=(100, 39)).astype(np.float32)
    np.testing.assert_array_equal(a.reward(x), b.reward(x))
    np.testing.assert_array_equal(a.reference.states, b.reference.states)
    np.testing.assert_array_equal(a.dataset.states[a.dataset.indices()], b.dataset.states[b.dataset.indices()])
    assert a.rng.integers(1 << 30) == b.rng.integers(1 << 30)
    assert a.cadence.next_step == b.cadence.next_step and a.updates == b.updates == 1
    # the optimiser continues identically
    a.on_segments(ep, segs[:8])
    b.on_segments(ep, segs[:8])
    a.update(2 * cfg.mvr.update_every)
    b.update(2 * cfg.mvr.update_every)
    np.testing.assert_allclose(a.reward(x), b.reward(x), atol=1e-6)
