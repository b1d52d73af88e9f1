"""RoboCLIP: one end-of-episode reward on the final transition (TQC and PPO), the state model, checkpoints."""

import numpy as np
import pytest

from core.config import ConfigError
from core.state_io import load_tree, save_tree
from methods.base import Episode, RewardShape, Segment
from methods.roboclip import RoboClip
from runtime.agents import rollout_transitions
from runtime.config import resolve_config
from runtime.runs import RunDir
from runtime.session import TrainingSession
from runtime.shaping import shaped_reward
from runtime.video import VideoScorer
from tasks import get_task

TINY = {"method": "roboclip", "vlm.backbone": "synthetic", "env.n_envs": 2, "agent.learning_starts": 200,
        "agent.batch_size": 32, "agent.net_arch": "32,32", "agent.gradient_steps": 1, "agent.buffer_size": 20000,
        "eval.episodes": 1, "eval.every": 1000, "checkpoint.every": 1000, "roboclip.update_every": 500,
        "log.progress": False, "log.tensorboard": False}


def _session(tmp_path, suite, task, **extra):
    cfg = resolve_config({**TINY, "suite": suite, "task": task, "out": str(tmp_path), **extra})
    spec = get_task(suite, task)
    run = RunDir(tmp_path / "r")
    run.create(cfg, spec)
    run.write_eval([])
    session = TrainingSession(cfg, spec, run)
    ended = []
    original = session.method.episode_bonus

    def spy(ep):
        bonus = original(ep)
        ended.append((ep, bonus))
        return bonus

    session.method.episode_bonus = spy
    return session, ended, spec, run


def _expected_similarity(spec, ep, bias):
    """The synthetic backbone's score of the whole episode seen from the biased view (cosine units: 0.20 + 0.04 *
    mean progress + bias)."""
    return 0.20 + 0.04 * float(np.mean(spec.progress(ep.observations.astype(np.float64)))) + bias


def test_bonus_is_added_once_at_the_last_transition_and_survives_relabels(tmp_path):
    session, ended, spec, run = _session(tmp_path, "humanoid", "stand", steps=800, **{
        "roboclip.weight": 2.0, "synthetic.bias": "cam_default=0.01"})
    session.learn()
    buf, n_envs = session.buffer, 2
    assert session.method.view == "cam_default" and len(ended) >= 5
    expected = np.zeros_like(buf.bonus[: buf.pos])
    for ep, bonus in ended:
        assert bonus == pytest.approx(2.0 * _expected_similarity(spec, ep, 0.01), rel=1e-5)
        expected[ep.end_step // n_envs - 1, ep.env_rank] = bonus  # the vector step that ended the episode
    np.testing.assert_allclose(buf.bonus[: buf.pos], expected, rtol=1e-6)
    assert np.count_nonzero(buf.bonus[: buf.pos]) == len(ended)  # once per episode, nowhere else
    final = buf.bonus[: buf.pos] != 0
    assert (buf.dones[: buf.pos][final] == 1).all()
    np.testing.assert_allclose(buf.rewards[: buf.pos], buf.task_rewards[: buf.pos] + expected, rtol=1e-6)
    buf.relabel(lambda o, r_task, bonus: shaped_reward(r_task, 0.0, 0.0, 1.0, bonus))  # keeps the bonus, once
    np.testing.assert_allclose(buf.rewards[: buf.pos], buf.task_rewards[: buf.pos] + expected, rtol=1e-6)
    assert run.read_eval()[-1]["step"] == 800


def test_original_variant_trains_ppo_with_the_bonus_in_its_rollouts(tmp_path):
    session, ended, spec, run = _session(tmp_path, "humanoid", "stand", steps=512, variant="original", **{
        "roboclip.ppo_n_steps": 64, "synthetic.bias": "cam_default=0.02"})
    from stable_baselines3 import PPO

    assert isinstance(session.agent, PPO) and session.buffer is None
    assert session.agent.n_steps == 64 and session.agent.batch_size == 128 and session.agent.ent_coef == 0.5
    assert rollout_transitions(session.cfg) == 128
    stored = []
    add = session.agent.rollout_buffer.add
    session.agent.rollout_buffer.add = lambda *a, **k: (stored.append(np.array(a[2], copy=True)), add(*a, **k))[1]
    session.learn()
    assert ended
    for ep, bonus in ended:
        if ep.length < spec.episode_steps:  # a fall (terminated): PPO stores the reward without bootstrapping
            r = stored[ep.end_step // 2 - 1][ep.env_rank]
            assert r == pytest.approx(ep.task_rewards[-1] + bonus, rel=1e-5)
            assert bonus == pytest.approx(_expected_similarity(spec, ep, 0.02), rel=1e-5)
    assert len(run.read_eval()) == 1 and run.read_eval()[-1]["step"] == 512


def test_variants_pick_their_backbones_and_one_clip_per_episode(tmp_path):
    spec = get_task("cw10", "push")
    adapted = RoboClip(resolve_config({"method": "roboclip", "steps": 100}), spec)
    original = RoboClip(resolve_config({"method": "roboclip", "variant": "original", "steps": 100}), spec)
    assert adapted.filming.backbone == "viclip-l" and adapted.filming.options == {} and adapted.view == "corner2"
    assert adapted.filming.views == ("corner2",)
    # RoboCLIP's metaworld_envs.py feeds S3D 0-255 (its /255 is commented out)
    assert original.filming.backbone == "s3d-howto100m"
    assert original.filming.options == {"normalize": False, "pixels": "raw"}
    assert (adapted.filming.segment_length, adapted.filming.segment_stride) == (0, 0)
    # no per-step reward; the bonus on the final transition; the task reward scaled (RewardShape, always applied)
    assert adapted.shape == RewardShape(episode_bonus=True)
    cfg = resolve_config({"method": "roboclip", "vlm.backbone": "synthetic", "steps": 100})
    scorer = VideoScorer(cfg, spec, "synthetic", None, length=0, stride=0)
    obs = np.random.default_rng(0).normal(size=(37, 39)).astype(np.float32)
    segs = scorer.score_episode(Episode(0, 0, obs, np.zeros(37, np.float32), np.zeros(37, np.float32)), ["corner2"])
    assert len(segs) == 1 and segs[0].states.shape == (37, 39)
    assert segs[0].score == pytest.approx(0.20 + 0.04 * float(np.mean(spec.progress(obs.astype(np.float64)))),
                                          rel=1e-5)


def _episode(i, rng, length=40):
    obs = rng.normal(size=(length, 39)).astype(np.float32)
    return Episode(i, 0, obs, np.ones(length, np.float32), np.zeros(length, np.float32), end_step=length * (i + 1))


def _feed(m, ep, score):
    m.on_episode(ep)
    if m.wants_render(ep):
        m.on_segments(ep, [Segment(states=ep.observations, view=m.view, embedding=np.array([score, 0.0]), score=score,
                               episode_index=ep.index)])
    return m.episode_bonus(ep)


def test_unfilmed_episodes_get_the_state_models_prediction():
    cfg = resolve_config({"method": "roboclip", "vlm.backbone": "synthetic", "steps": 100, "roboclip.render_every": 2,
                          "roboclip.weight": 3.0, "roboclip.hidden": 32, "roboclip.update_every": 100})
    m = RoboClip(cfg, get_task("cw10", "push"))
    rng = np.random.default_rng(0)
    assert _feed(m, _episode(0, rng), 0.4) == pytest.approx(1.2)  # filmed: weight * similarity
    assert _feed(m, _episode(1, rng), 0.9) == 0.0  # not filmed, no model yet
    for i in range(2, 12):
        _feed(m, _episode(i, rng), 0.1 * i)
    report = m.update(100)
    assert report.metrics["updates"] == 1 and not report.reward_changed
    ep = _episode(13, rng)
    assert m.wants_render(ep) is None
    assert _feed(m, ep, 0.0) == pytest.approx(3.0 * float(m.f(ep.observations)[:, 0].mean()), rel=1e-6)
    assert m.counts == {"episodes": 13, "filmed": 6, "predicted": 1, "short_episodes": 0}


def test_state_survives_checkpoint_and_resume(tmp_path):
    cfg = resolve_config({"method": "roboclip", "vlm.backbone": "synthetic", "steps": 100, "roboclip.render_every": 2,
                          "roboclip.hidden": 32, "roboclip.update_every": 100, "roboclip.max_epochs": 3})
    spec = get_task("cw10", "push")
    a, b = RoboClip(cfg, spec), RoboClip(cfg, spec)
    rng = np.random.default_rng(1)
    for i in range(10):
        _feed(a, _episode(i, rng), 0.05 * i)
    a.update(100)
    save_tree(a.state_dict(), tmp_path / "m")
    b.load_state_dict(load_tree(tmp_path / "m"))
    assert (b.counts, b.cadence.next_step, b.updates) == (a.counts, a.cadence.next_step, a.updates)
    assert (a.cadence.next_step, a.updates) == (200, 1)
    eps = [_episode(i, rng) for i in range(10, 16)]
    assert [_feed(a, e, 0.3) for e in eps] == [_feed(b, e, 0.3) for e in eps]
    a.update(200)
    b.update(200)
    x = rng.normal(size=(20, 39)).astype(np.float32)
    np.testing.assert_allclose(a.f(x), b.f(x), atol=1e-6)


def test_pixel_range_follows_the_repository_per_domain_and_can_be_chosen():
    cw10, humanoid = get_task("cw10", "push"), get_task("humanoid", "walk")

    def options(spec, **kv):  # noqa: ANN001, ANN003, ANN202
        return RoboClip(resolve_config({"method": "roboclip", "steps": 100, **kv}), spec).filming.options

    assert options(humanoid, variant="original") == {"normalize": False, "pixels": "unit"}  # the kitchen wrapper's /255
    assert options(cw10, variant="original", **{"roboclip.pixels": "unit"}) == {"normalize": False, "pixels": "unit"}
    # adapted on S3D (the backbone ablation) keeps S3D's documented [0, 1] and the cosine
    assert options(cw10, **{"vlm.backbone": "s3d-howto100m"}) == {"pixels": "unit"}
    assert options(cw10, **{"vlm.backbone": "s3d-howto100m", "roboclip.pixels": "raw"}) == {"pixels": "raw"}
    with pytest.raises(ValueError, match="roboclip.pixels='raw' applies to the s3d-howto100m backbone only"):
        options(cw10, **{"roboclip.pixels": "raw"})
    with pytest.raises(ConfigError, match="roboclip.pixels must be one of auto, unit, raw, got 'bytes'"):
        resolve_config({"method": "roboclip", "roboclip.pixels": "bytes"})
