"""FuRL: losses by hand, positives, the sample-time reward, the relay schedule and agent, checkpoint and resume."""

import csv

import numpy as np
import pytest
import torch
from gymnasium import spaces

from core.state_io import load_tree, save_tree
from methods.base import Episode, Segment
from methods.furl import Furl
from methods.furl.buffers import EmbeddingBuffers, positive_mask
from methods.furl.heads import NumpyHeads, ProjectionHeads, loss_after_success, loss_before_success
from methods.furl.relay import RelaySchedule
from runtime.agents import ShapedReplayBuffer
from runtime.config import resolve_config
from runtime.runs import RunDir, run_dir
from runtime.session import TrainingSession
from tasks import get_task
from tests.conftest import train_killed_then_resumed


def test_loss_before_success_by_hand():
    cos = torch.tensor([0.2, 0.25, 0.9])
    dist = torch.tensor([0.1, 0.5, 0.2])
    # ordered pairs (d_i < d_j - 0.25): (0, 1) and (2, 1); c_0 - c_1 = -0.05 -> relu(0.1 + 0.05) = 0.15,
    # c_2 - c_1 = 0.65 -> 0; summed over j, averaged over the 3 rows: 0.05
    assert float(loss_before_success(cos, dist, 0.1, 0.25)) == pytest.approx(0.05, abs=1e-7)
    assert float(loss_before_success(torch.tensor([0.5, 0.2, 0.9]), dist, 0.1, 0.25)) == 0.0


def test_loss_after_success_by_hand():
    pos, lag, neg = torch.tensor([0.5, 0.1]), torch.tensor([0.45, 0.3]), torch.tensor([0.7, -0.5])
    # neg - pos = (0.2, -0.6): only the first within the margin -> mean 0.1;
    # lag - pos = (-0.05, 0.2): both within the margin, raw differences -> mean 0.075
    assert float(loss_after_success(pos, lag, neg, 0.1)) == pytest.approx(0.175, abs=1e-7)
    pos.requires_grad_(True)
    loss_after_success(pos, lag, neg, 0.1).backward()
    np.testing.assert_allclose(pos.grad.numpy(), [-1.0, -0.5])  # -(1 + 1)/2 and -(0 + 1)/2


def test_heads_reward_is_the_cosine_of_the_projections_and_numpy_agrees():
    torch.manual_seed(0)
    heads = ProjectionHeads(8, 16, 4)
    img, text = torch.randn(5, 8), torch.randn(8)
    expected = torch.nn.functional.cosine_similarity(heads.image(img), heads.text(text)[None].expand(5, -1), dim=-1)
    np.testing.assert_allclose(heads.cosine(img, text[None]).detach().numpy(), expected.detach().numpy(), atol=1e-6)
    np.testing.assert_allclose(NumpyHeads(heads, text.numpy()).reward(img.numpy()), expected.detach().numpy(),
                               atol=1e-5)


def test_positives_are_the_frames_up_to_the_first_success_and_its_run():
    np.testing.assert_array_equal(positive_mask([0, 0, 1, 1, 0, 1]), [1, 1, 1, 1, 0, 0])
    np.testing.assert_array_equal(positive_mask([0, 1]), [1, 1])
    assert not positive_mask([0, 0, 0]).any() and positive_mask([1, 1, 1]).all()


def test_lagged_positive_is_lag_frames_earlier_in_the_same_episode():
    buf = EmbeddingBuffers(capacity=8, lag=2)
    buf.add_positive(np.arange(3, dtype=np.float32)[:, None] + 10, episode=0)  # frames 10, 11, 12
    buf.add_positive(np.arange(4, dtype=np.float32)[:, None] + 20, episode=1)  # frames 20, 21, 22, 23
    np.testing.assert_array_equal(buf.valid(), [2, 5, 6])
    assert not buf.ready()  # no negative yet
    buf.add_negative(np.array([[-1.0]]))
    pos, lag, neg = buf.sample(50, np.random.default_rng(0))
    np.testing.assert_array_equal(pos - lag, 2.0)
    assert set(pos[:, 0]) <= {12.0, 22.0, 23.0} and (neg == -1).all()


def test_relay_alternates_on_the_segment_length_and_swaps_who_starts():
    sched = RelaySchedule(2, (3,), np.random.default_rng(0))
    pattern = []
    for _ in range(7):
        pattern.append(sched.relay_envs().copy())
        sched.advance()
    np.testing.assert_array_equal(np.array(pattern)[:, 0], [0, 0, 0, 1, 1, 1, 0])
    sched.episode_end(0)  # env 0 restarts with the relay agent first; env 1 keeps its schedule
    seen = []
    for _ in range(4):
        seen.append(sched.relay_envs().copy())
        sched.advance()
    np.testing.assert_array_equal(np.array(seen)[:, 0], [1, 1, 1, 0])
    np.testing.assert_array_equal(np.array(seen)[:, 1], [0, 0, 1, 1])  # env 1 at steps 7..10: 7 // 3 = 2 -> FuRL
    sched.active = False
    assert not sched.relay_envs().any()


def test_segment_lengths_are_drawn_from_the_configured_set():
    sched = RelaySchedule(1, (2, 5), np.random.default_rng(3))
    lengths = set()
    for _ in range(40):
        length = int(sched.length[0])
        lengths.add(length)
        switches = []
        for _ in range(12):
            switches.append(bool(sched.relay_envs()[0]))
            sched.advance()
        first = switches[0]
        assert switches == [first ^ bool((t // length) % 2) for t in range(12)]
        sched.episode_end(0)
    assert lengths == {2, 5}


def _cfg(**extra):
    return resolve_config({"method": "furl", "vlm.backbone": "synthetic", "suite": "cw10", "task": "push",
                           "steps": 2000, "env.n_envs": 1, "furl.hidden": 32, "furl.proj_batch_size": 16,
                           "furl.max_epochs": 5, "furl.update_every": 1000, "furl.relay_threshold": 10,
                           "agent.learning_starts": 0, **extra})


def _episode(i, rng, successes, rank=0):
    n = len(successes)
    return Episode(i, rank, rng.normal(size=(n, 39)).astype(np.float32), rng.normal(size=n).astype(np.float32),
                   np.asarray(successes, np.float32), end_step=100 * (i + 1))


def _film(m, ep, stride=2):
    """The one-frame segments the scorer would return: synthetic 2-d embeddings, a frame every ``stride`` steps."""
    m.on_episode(ep)
    segs = []
    for t in range(0, ep.length, stride):
        s = np.tanh(ep.observations[t, 0])
        segs.append(Segment(states=ep.observations[t:t + 1], view=m.view, embedding=np.array([s, np.sqrt(1 - s * s)]),
                            score=float(s), episode_index=ep.index, start=t))
    m.on_segments(ep, segs)


def test_episodes_fill_positives_negatives_and_stop_the_relay_at_the_threshold():
    m = Furl(_cfg(**{"furl.frame_stride": 2}), get_task("cw10", "push"))
    m.set_text_embedding(np.array([1.0, 0.0]))
    rng = np.random.default_rng(0)
    assert m.sparse and m.relay_active and m.embeddings.lag == 5  # round(gap 10 / stride 2)
    _film(m, _episode(0, rng, [0] * 12))  # a failure: 6 filmed frames, all negatives
    assert (m.embeddings.neg_size, m.embeddings.pos_size, m.counts["positives"]) == (6, 0, 0)
    succ = [0] * 5 + [1, 1] + [0] * 5  # first success at step 5, then one more: 7 positive states
    _film(m, _episode(1, rng, succ))
    # filmed states t = 0, 2, 4, 6 show steps <= 5 or the success run (t - 1 = 5): 4 positive frames
    assert (m.counts["positives"], m.embeddings.pos_size) == (7, 4) and m.relay_active
    _film(m, _episode(2, rng, succ))
    assert m.counts["positives"] == 14 and not m.relay_active and m.relay_stopped_at == 300
    assert not m.schedule.relay_envs().any()


def test_sample_time_reward_is_success_minus_one_plus_rho_r_vlm():
    m = Furl(_cfg(**{"furl.min_frames": 4, "furl.frame_stride": 1}), get_task("cw10", "push"))
    m.set_text_embedding(np.array([1.0, 0.0]))
    rng = np.random.default_rng(1)
    obs, nxt = rng.normal(size=(6, 39)).astype(np.float32), rng.normal(size=(6, 39)).astype(np.float32)
    r_task, succ = rng.normal(size=6).astype(np.float32), np.array([0, 1, 0, 1, 1, 0], np.float32)
    np.testing.assert_array_equal(m.batch_reward(obs, nxt, r_task, succ), succ - 1)  # r_vlm = 0 before g is fitted
    for i in range(6):
        _film(m, _episode(i, rng, [0] * 20), stride=1)
    m.update(1000)  # projection steps and the first fit of g
    v = m.reward(nxt)
    assert m.counts["embedder_fits"] == 1 and np.abs(v).max() > 0 and np.abs(v).max() <= 1 + 1e-6
    np.testing.assert_allclose(m.batch_reward(obs, nxt, r_task, succ), succ - 1 + 0.05 * v, rtol=1e-6)
    np.testing.assert_array_equal(m.task_reward_batch(obs, nxt, r_task, succ), succ - 1)
    humanoid = Furl(_cfg(suite="humanoid", task="stand"), get_task("humanoid", "stand"))
    assert not humanoid.sparse  # no success flag: FuRL's reward on top of r_task, as the MVR paper ran it
    np.testing.assert_array_equal(humanoid.task_reward_batch(obs, nxt, r_task, succ), r_task)


def test_buffer_hook_recomputes_the_reward_of_each_sampled_transition():
    buf = ShapedReplayBuffer(64, spaces.Box(-np.inf, np.inf, (3,)), spaces.Box(-1, 1, (1,)), n_envs=2, seed=0)
    rng = np.random.default_rng(0)
    for _ in range(20):
        obs = rng.normal(size=(2, 3))
        infos = [{"success": float(rng.integers(2))} for _ in range(2)]
        buf.stage_parts(rng.normal(size=2).astype(np.float32), None)
        buf.add(obs, obs + 100.0, np.zeros((2, 1)), np.full(2, 7.0), np.zeros(2), infos)
    buf.batch_reward = lambda o, no, r, s: 10 * s + r + 0 * no[:, 0]
    batch = buf.sample(40)
    obs = batch.observations.numpy()
    np.testing.assert_allclose(batch.next_observations.numpy(), obs + 100.0, rtol=1e-6)
    for o, r in zip(obs, batch.rewards.numpy()[:, 0], strict=True):
        row, env = (int(x[0]) for x in np.nonzero(np.all(buf.observations == o, axis=-1)))
        assert r == pytest.approx(10 * buf.successes[row, env] + buf.task_rewards[row, env], rel=1e-6)
    view = buf.view(lambda o, no, r, s: s - 1, seed=5)  # the relay agent's: own generator, task part only
    vb = view.sample(40)
    assert view.pos == buf.pos and not np.array_equal(vb.observations.numpy(), obs)
    assert set(np.unique(vb.rewards.numpy())) <= {-1.0, 0.0}


def test_state_survives_checkpoint_and_resume(tmp_path):
    cfg = _cfg(**{"furl.min_frames": 4, "furl.frame_stride": 1, "env.n_envs": 2})
    spec = get_task("cw10", "push")
    a, b = Furl(cfg, spec), Furl(cfg, spec)
    rng = np.random.default_rng(2)
    a.set_text_embedding(np.array([1.0, 0.0]))
    for i in range(5):
        _film(a, _episode(i, rng, [0] * 15 + [1] * 5 if i % 2 else [0] * 20, rank=i % 2), stride=1)
    a.update(1000)
    for _ in range(5):
        a.schedule.advance()
    save_tree(a.state_dict(), tmp_path / "m")
    b.load_state_dict(load_tree(tmp_path / "m"))  # b never saw the text embedding: it comes with the state
    x = rng.normal(size=(30, 39)).astype(np.float32)
    np.testing.assert_array_equal(a.reward(x), b.reward(x))
    assert a.counts == b.counts and a.embeddings.ready() and b.embeddings.ready()
    np.testing.assert_array_equal(a.schedule.ep_step, b.schedule.ep_step)
    np.testing.assert_array_equal(a.schedule.length, b.schedule.length)
    assert [a.projection_step() for _ in range(3)] == [b.projection_step() for _ in range(3)]
    ep = _episode(9, rng, [0] * 20)
    _film(a, ep, stride=1)
    _film(b, ep, stride=1)
    a.update(2000)
    b.update(2000)
    np.testing.assert_allclose(a.reward(x), b.reward(x), atol=1e-6)


TINY = {"method": "furl", "vlm.backbone": "synthetic", "suite": "humanoid", "task": "stand", "env.n_envs": 2,
        "steps": 608, "eval.every": 304, "checkpoint.every": 304, "agent.learning_starts": 200,
        "agent.batch_size": 32, "agent.net_arch": "32,32", "agent.gradient_steps": 1, "agent.buffer_size": 20000,
        "eval.episodes": 1, "furl.relay_net_arch": "32,32", "furl.render_every": 1, "furl.update_every": 300,
        "furl.hidden": 32, "furl.max_epochs": 3, "furl.proj_batch_size": 32, "furl.relay_segments": "20,30",
        "log.progress": False, "log.tensorboard": False}


def _eval_rows(path):
    with open(path / "eval.csv") as f:
        return [{k: v for k, v in row.items() if k != "wall_s"} for row in csv.DictReader(f)]


@pytest.mark.slow
def test_relay_agent_acts_for_its_segments_and_a_killed_run_resumes_identically(tmp_path, monkeypatch):
    cfg = resolve_config({**TINY, "out": str(tmp_path / "a")})
    spec = get_task("humanoid", "stand")
    run = RunDir(run_dir(cfg))
    run.create(cfg, spec)
    run.write_eval([])
    session = TrainingSession(cfg, spec, run)
    m, agent, relay = session.method, session.agent, session.relay
    log = []
    choose = relay._choose

    def spy(obs, actions, buffer_actions):
        mask = m.schedule.relay_envs() if agent.num_timesteps >= agent.learning_starts else np.zeros(2, bool)
        out = choose(obs, actions, buffer_actions)
        log.append((mask, actions, out[0]))
        return out

    relay._choose = spy  # the installed hook calls relay._choose at every vector step
    session.learn()
    masks = np.array([e[0] for e in log])
    assert masks[:100].sum() == 0 and 0 < masks.sum() < masks.size  # nobody relays during warmup
    for mask, before, after in log:
        np.testing.assert_array_equal(after[~mask], before[~mask])  # the FuRL agent's own actions
        assert not np.any(np.all(after[mask] == before[mask], axis=-1))  # the relay agent's actions
    assert m.counts["relay_steps"] == int(masks.sum())
    assert relay.n_updates > 0 and m.counts["proj_updates"] > 0 and m.counts["embedder_fits"] > 0
    assert relay.agent.replay_buffer.base is session.buffer  # one buffer for both agents

    resumed = train_killed_then_resumed(resolve_config({**TINY, "out": str(tmp_path / "b")}), monkeypatch)
    assert resumed.status == "resumed"
    assert _eval_rows(run.path) == _eval_rows(resumed.path)
    a_dir, b_dir = run.path / "checkpoint", resumed.path / "checkpoint"
    with np.load(a_dir / "buffer.npz") as x, np.load(b_dir / "buffer.npz") as y:
        for k in ("observations", "actions", "rewards", "successes"):
            np.testing.assert_array_equal(x[k], y[k])
    a, b = load_tree(a_dir / "method"), load_tree(b_dir / "method")
    assert (a_dir / "relay.bin").read_bytes() == (b_dir / "relay.bin").read_bytes()
    np.testing.assert_array_equal(a["heads"]["model"]["image.0.weight"], b["heads"]["model"]["image.0.weight"])
    assert a["counts"] == b["counts"]
