"""VLM-RM: the goal-baseline reward in closed form, the state model fitted to it, checkpoints, a tiny run."""

import numpy as np

from core.state_io import load_tree, save_tree
from methods.base import Episode, RewardShape, Segment
from methods.vlm_rm import VlmRm
from methods.vlm_rm.reward import GoalBaselineReward
from runtime.config import resolve_config
from runtime.runs import RunDir
from runtime.session import TrainingSession
from tasks import get_task

G, B = np.array([[1.0, 0.0, 0.0]]), np.array([[0.0, 1.0, 0.0]])  # target and baseline: d = (1, -1, 0)


def test_alpha_zero_is_the_cosine_similarity():
    r = GoalBaselineReward(G, B, alpha=0.0)
    x = np.array([[0.6, 0.8, 0.0], [3.0, 0.0, 4.0], [-1.0, 0.0, 0.0]])  # not all unit: R normalises
    np.testing.assert_allclose(r(x), [0.6, 0.6, -1.0], atol=1e-6)
    rng = np.random.default_rng(0)
    t, b, x = rng.normal(size=(1, 16)), rng.normal(size=(1, 16)), rng.normal(size=(50, 16))
    cos = (x / np.linalg.norm(x, axis=1, keepdims=True)) @ (t[0] / np.linalg.norm(t))
    np.testing.assert_allclose(GoalBaselineReward(t, b, 0.0)(x), cos, atol=1e-6)


def test_alpha_one_depends_only_on_the_goal_baseline_direction():
    r = GoalBaselineReward(G, B, alpha=1.0)
    # x1 and x2 are unit vectors with the same component along d (<x, d> = -0.2) but far apart otherwise:
    # (x - g).d = -1.2, |d|^2 = 2, so R = 1 - 1.44 / 2 / 2 = 0.64 for both
    x1, x2 = [0.6, 0.8, 0.0], [0.0, 0.2, np.sqrt(0.96)]
    x3 = [0.8, 0.6, 0.0]  # <x, d> = 0.2: (x - g).d = -0.8, R = 1 - 0.64 / 4 = 0.84
    np.testing.assert_allclose(r(np.array([x1, x2, x3])), [0.64, 0.64, 0.84], atol=1e-6)


def test_alpha_half_and_several_prompts_by_hand():
    # P = 0.5 d d^T / 2 + 0.5 I; v = x1 - g = (-0.4, 0.8, 0); v P = (-0.3, 0.3, 0) + (-0.2, 0.4, 0) = (-0.5, 0.7, 0)
    np.testing.assert_allclose(GoalBaselineReward(G, B, 0.5)(np.array([[0.6, 0.8, 0.0]])), [1 - 0.74 / 2], atol=1e-6)
    # two target prompts: g is the mean of their unit embeddings (not re-normalised), as the VLM-RM code
    two = GoalBaselineReward(np.array([[2.0, 0.0, 0.0], [0.0, 0.0, 1.0]]), B, 0.0)
    np.testing.assert_allclose(two.goal, [0.5, 0.0, 0.5])
    np.testing.assert_allclose(two(np.array([[1.0, 0.0, 0.0]])), [1 - (0.25 + 0.25) / 2], atol=1e-6)
    # identical target and baseline (the synthetic backbone's prompts) leave no direction: the cosine
    np.testing.assert_allclose(GoalBaselineReward(G, G, 1.0)(np.array([[0.6, 0.8, 0.0]])), [0.6], atol=1e-6)


def _cfg(**extra):
    return resolve_config({"method": "vlm-rm", "vlm.backbone": "synthetic", "suite": "cw10", "task": "push",
                           "steps": 2000, "vlm_rm.hidden": 64, "vlm_rm.max_epochs": 200, "vlm_rm.patience": 20,
                           "vlm_rm.update_every": 1000, **extra})


def _frames(rng, n_episodes=12, per=20, offset=0.0, span=0.8):
    """One-frame segments whose embedding angle encodes tanh(state[0]): the CLIP score R = cos is known."""
    segs = []
    for ep in range(n_episodes):
        for k in range(per):
            s = (rng.normal(size=39) * np.r_[1.0, np.full(38, 0.1)]).astype(np.float32)
            score = offset + span * np.tanh(s[0])
            emb = np.array([score, np.sqrt(1 - score**2), 0.0], np.float32)
            segs.append(Segment(states=s[None], view="corner2", embedding=emb, score=score, episode_index=ep,
                                start=8 * k))
    return segs


def _ep(index=0):
    """The episode handed to on_segments beside its segments (only its return and success enter diagnostics)."""
    return Episode(index, 0, np.zeros((4, 39), np.float32), np.ones(4, np.float32), np.zeros(4, np.float32))


def _method(cfg):
    m = VlmRm(cfg, get_task("cw10", "push"))
    m.set_prompt_embeddings(G, B)  # alpha 0.5 of the default config
    return m


def test_state_model_regresses_the_clip_reward_and_asks_for_a_relabel():
    cfg = _cfg()
    m = _method(cfg)
    assert m.view == "corner2" and m.filming.segment_length == 1 and m.filming.segment_stride == 8
    assert m.shape == RewardShape(weight=1.0, per_step=True)  # MVR's code adds the fitted score unscaled
    rng = np.random.default_rng(0)
    segs = _frames(rng)
    m.on_segments(_ep(), segs)
    expected = m.clip_reward(np.stack([s.embedding for s in segs]))
    np.testing.assert_allclose(m.data.targets[: len(segs), 0], expected)
    assert m.update(999) is None  # not due
    np.testing.assert_array_equal(m.reward(np.zeros((3, 39), np.float32)), 0.0)  # nothing fitted yet
    report = m.update(1000)
    assert report.reward_changed and report.metrics["updates"] == 1 and report.metrics["val_rows"] > 0
    states = (rng.normal(size=(400, 39)) * np.r_[1.0, np.full(38, 0.1)]).astype(np.float32)
    s = 0.8 * np.tanh(states[:, 0])
    target = m.clip_reward(np.stack([s, np.sqrt(1 - s**2), np.zeros_like(s)], 1))
    assert np.corrcoef(m.reward(states), target)[0, 1] > 0.9
    assert m.cadence.next_step == 2000


def test_the_standardised_fit_is_the_unit_fit_mapped_affinely():
    # targets a + b * t fitted on z-scores, folded back into the last layer: the same z-space fit for any a, b > 0,
    # so the fitted function is the unit-scale one mapped affinely (to float precision)
    import torch

    from methods.common import RegressionData, StateModel, StateModelFit, fit_regression

    rng = np.random.default_rng(0)
    x = rng.normal(size=(300, 5)).astype(np.float32)
    t = np.tanh(x[:, 0])

    def fit(a: float, b: float) -> np.ndarray:
        torch.manual_seed(0)
        model = StateModel(5, 32, 1)
        opt = torch.optim.AdamW(model.parameters(), lr=5e-4, weight_decay=1e-3)
        data = RegressionData(300)
        data.add(x, a + b * t, np.arange(300) // 10)
        out = fit_regression(model, opt, data, StateModelFit(max_epochs=30), np.random.default_rng(1),
                             standardize=True)
        assert out["epochs"] >= 1
        with torch.no_grad():
            return model(torch.from_numpy(x)).numpy()[:, 0].astype(np.float64)

    cosine, unit = fit(0.22, 0.02), fit(0.0, 1.0)
    np.testing.assert_allclose((cosine - 0.22) / 0.02, unit, atol=2e-3)


def test_at_a_real_clips_range_the_standardised_fit_keeps_the_differences():
    # CLIP cosines 0.22 + 0.02 * tanh: fitted on z-scores the state model follows them; fitted raw, it loses them
    def fitted(standardize: bool) -> float:
        m = _method(_cfg(**{"vlm_rm.standardize_targets": standardize, "vlm_rm.max_epochs": 50,
                            "vlm_rm.patience": 5}))  # the section's default fit
        rng = np.random.default_rng(0)
        m.on_segments(_ep(), _frames(rng, offset=0.22, span=0.02))
        m.update(1000)
        states = (rng.normal(size=(400, 39)) * np.r_[1.0, np.full(38, 0.1)]).astype(np.float32)
        return float(np.corrcoef(m.reward(states), np.tanh(states[:, 0]))[0, 1])

    assert fitted(True) > 0.9
    assert fitted(False) < 0.8  # at 0.8 * tanh the raw fit reaches 0.97 too: the scale alone hurts it


def test_too_few_frames_skips_the_fit():
    m = _method(_cfg(**{"vlm_rm.min_frames": 1000}))
    m.on_segments(_ep(), _frames(np.random.default_rng(1), 2, 5))
    report = m.update(1000)
    assert not report.reward_changed and report.metrics["skipped_too_few_frames"] == 1.0 and m.f is None


def test_state_survives_checkpoint_and_resume(tmp_path):
    cfg = _cfg(**{"vlm_rm.max_epochs": 5})
    a, b = _method(cfg), _method(cfg)
    rng = np.random.default_rng(2)
    a.on_segments(_ep(), _frames(rng))
    a.update(1000)
    save_tree(a.state_dict(), tmp_path / "m")
    b.load_state_dict(load_tree(tmp_path / "m"))
    x = rng.normal(size=(64, 39)).astype(np.float32)
    np.testing.assert_array_equal(a.reward(x), b.reward(x))
    assert (a.cadence.next_step, a.updates, len(a.data)) == (b.cadence.next_step, b.updates, len(b.data))
    assert (a.cadence.next_step, a.updates, len(a.data)) == (2000, 1, 240)
    more = _frames(rng, 4)
    for m in (a, b):  # the optimiser, the data and the generator continue identically
        m.on_segments(_ep(1), more)
        m.update(2000)
    np.testing.assert_allclose(a.reward(x), b.reward(x), atol=1e-6)


def test_tiny_run_relabels_the_buffer_with_the_fitted_model(tmp_path):
    suite, task, steps = "humanoid", "stand", 800  # humanoid episodes end early: frames come soon
    cfg = resolve_config({
        "method": "vlm-rm", "vlm.backbone": "synthetic", "suite": suite, "task": task, "steps": steps,
        "env.n_envs": 2, "agent.learning_starts": 200, "agent.batch_size": 32, "agent.net_arch": "32,32",
        "agent.gradient_steps": 1, "agent.buffer_size": 20000, "eval.episodes": 1, "eval.every": 400,
        "checkpoint.every": 400, "vlm_rm.update_every": 300, "vlm_rm.render_every": 1, "vlm_rm.hidden": 32,
        "vlm_rm.max_epochs": 5, "log.progress": False, "log.tensorboard": False, "out": str(tmp_path)})
    spec = get_task(suite, task)
    run = RunDir(tmp_path / "r")
    run.create(cfg, spec)
    run.write_eval([])
    session = TrainingSession(cfg, spec, run)
    session.learn()
    m, buf = session.method, session.buffer
    fits = [u for u in run.read_updates() if u.get("updates")]
    assert m.updates >= 1 and fits and all(u["relabeled"] > 0 for u in fits)
    rows = buf.pos
    obs = buf.observations[:rows].reshape(-1, spec.obs_dim)
    # every stored reward, relabeled or shaped online after the last fit, is r_task + w * f(s)
    np.testing.assert_allclose(buf.rewards[:rows].reshape(-1),
                               buf.task_rewards[:rows].reshape(-1) + m.shape.weight * m.reward(obs), rtol=1e-5,
                               atol=1e-6)
    assert not np.allclose(buf.rewards[:rows], buf.task_rewards[:rows])
    evals = run.read_eval()
    assert evals[-1]["step"] == steps and "r_vlm_mean" in evals[-1]
