"""MVR's relevance model, losses, reward table, dataset and reference set against closed forms."""

import math

import numpy as np
import pytest
import torch

from core.state_io import load_tree, save_tree
from methods.mvr.data import ReferenceSet, SegmentDataset
from methods.mvr.relevance import NumpyRelevance, RelevanceModel, matching_loss, regularisation_loss
from methods.mvr.reward import TabulatedReward, direct_r_vlm


def sig(x):
    return 1 / (1 + math.exp(-x))


def test_matching_loss_closed_form():
    f_i, f_j = torch.tensor([0.3, -0.2]), torch.tensor([0.1, 0.4])
    psi_i, psi_j = torch.tensor([0.9, 0.2]), torch.tensor([0.1, 0.2])
    # pair 1: h_vid = sigma(0.8), d = 0.2; pair 2: h_vid = 0.5 (equal scores), d = -0.6
    h1, d1, d2 = sig(0.8), 0.2, -0.6
    l1 = -(h1 * math.log(sig(d1)) + (1 - h1) * math.log(1 - sig(d1)))
    l2 = -(0.5 * math.log(sig(d2)) + 0.5 * math.log(1 - sig(d2)))
    assert matching_loss(f_i, f_j, psi_i, psi_j).item() == pytest.approx((l1 + l2) / 2, abs=1e-6)
    # the soft target 0.5 is minimised at equal relevance, where the loss is log 2
    z = torch.zeros(1)
    assert matching_loss(z, z, z, z).item() == pytest.approx(math.log(2), abs=1e-7)
    # score_scale multiplies the score difference inside h_vid
    h = sig(100 * 0.8)
    expect = -(h * math.log(sig(d1)) + (1 - h) * math.log(1 - sig(d1)))
    got = matching_loss(f_i[:1], f_j[:1], psi_i[:1], psi_j[:1], score_scale=100.0).item()
    assert got == pytest.approx(expect, abs=1e-6)


def test_regularisation_loss_closed_form():
    vid_i = torch.tensor([[3.0, 4.0], [1.0, 0.0]])  # normalised inside: (0.6, 0.8)
    vid_j = torch.tensor([[0.0, 2.0], [1.0, 0.0]])
    g_i = torch.tensor([[0.5, 0.5], [0.2, 0.0]])  # mean embeddings, not re-normalised
    g_j = torch.tensor([[1.0, 0.0], [0.5, 0.0]])
    # |0.8 - 0.5| = 0.3 and |1.0 - 0.1| = 0.9
    assert regularisation_loss(vid_i, vid_j, g_i, g_j).item() == pytest.approx(0.6, abs=1e-6)


def test_relevance_is_a_cosine_in_minus_one_one_and_numpy_copy_agrees():
    torch.manual_seed(0)
    model = RelevanceModel(obs_dim=7)
    x = torch.randn(2000, 7) * 50
    with torch.no_grad():
        f = model(x).numpy()
    assert f.min() >= -1 - 1e-6 and f.max() <= 1 + 1e-6
    np.testing.assert_allclose(NumpyRelevance(model)(x.numpy()), f, atol=2e-5)
    # f equals <normalize(g_rel), normalize(g_state(s))> by construction
    with torch.no_grad():
        e = model.g_state(x[:3])
        direct = (e / e.norm(dim=1, keepdim=True)) @ (model.g_rel[0] / model.g_rel[0].norm())
    np.testing.assert_allclose(direct.numpy(), f[:3], atol=1e-6)


def test_segment_summary_is_the_temporal_mean_without_renormalising():
    torch.manual_seed(1)
    model = RelevanceModel(obs_dim=4, hidden=16, embed_dim=8)
    seg = torch.randn(3, 5, 4)
    f_mean, gbar = model.segment_summary(seg)
    with torch.no_grad():
        np.testing.assert_allclose(f_mean.detach().numpy(), model(seg).mean(1).numpy(), atol=1e-6)
        emb = model.embed(seg)
        np.testing.assert_allclose(gbar.detach().numpy(), emb.mean(1).numpy(), atol=1e-6)
    assert (gbar.norm(dim=1) < 1 + 1e-6).all()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_tabulated_r_vlm_matches_direct_mean(seed):
    torch.manual_seed(seed)
    model = NumpyRelevance(RelevanceModel(obs_dim=9))
    rng = np.random.default_rng(seed)
    ref = model(rng.normal(size=(640, 9)).astype(np.float32))
    table = TabulatedReward(ref)
    f = model(rng.normal(size=(5000, 9)).astype(np.float32) * 3)
    np.testing.assert_allclose(table(f), direct_r_vlm(f, ref), atol=1e-4)
    assert np.abs(table(f) - direct_r_vlm(f, ref)).max() < 1e-6


def test_r_vlm_is_non_positive_increasing_and_largest_at_the_top_of_the_reference():
    ref = np.array([-0.5, 0.0, 0.2, 0.4])
    table = TabulatedReward(ref)
    a = np.linspace(-1, 1, 1001)
    r = table(a)
    assert (r <= 0).all() and (np.diff(r) >= 0).all()
    # at f = the top of D_ref: mean_j log sigma(0.4 - f_j); near 0 for states far above the reference
    top = np.mean([math.log(sig(0.4 - x)) for x in ref])
    assert table(np.array([0.4]))[0] == pytest.approx(top, abs=1e-6)
    far = TabulatedReward(np.full(10, -1.0))
    assert far(np.array([1.0]))[0] == pytest.approx(math.log(sig(2.0)), abs=1e-6)  # -0.127
    assert TabulatedReward(np.full(10, -1.0))(np.array([-1.0]))[0] == pytest.approx(-math.log(2), abs=1e-6)


def _segments(n, t=6, dim=3, offset=0):
    # states encode (segment id, time step) so any reordering or transposition is visible
    seg = np.zeros((n, t, dim), np.float32)
    for i in range(n):
        for k in range(t):
            seg[i, k] = [offset + i, k, -k]
    return seg


def test_reference_set_keeps_states_and_scores_aligned_and_in_time_order():
    ref = ReferenceSet(k=3)
    seg = _segments(5)
    scores = np.array([0.1, 0.9, 0.5, 0.7, 0.2])
    ref.update(seg, scores, seq=np.arange(5))
    np.testing.assert_allclose(ref.scores, [0.9, 0.7, 0.5])
    np.testing.assert_array_equal(ref.states[:, 0, 0], [1, 3, 2])  # each state sequence beside its own score
    np.testing.assert_array_equal(ref.states[0, :, 1], np.arange(6))  # time order kept
    # a better segment arrives later; the worst is pushed out
    changed = ref.update(_segments(1, offset=10), np.array([0.8]), seq=np.array([10]))
    assert changed
    np.testing.assert_allclose(ref.scores, [0.9, 0.8, 0.7])
    np.testing.assert_array_equal(ref.states[:, 0, 0], [1, 10, 3])
    assert not ref.update(_segments(1, offset=20), np.array([0.0]), seq=np.array([20]))
    assert ref.flat_states().shape == (18, 3)


def test_reference_scores_are_averaged_over_the_views_of_one_sequence():
    ref = ReferenceSet(k=2)
    seg = _segments(2)
    # sequence 7 seen from two views (0.9 and 0.1 -> 0.5); sequence 8 from one view (0.6)
    ref.update(np.stack([seg[0], seg[0], seg[1]]), np.array([0.9, 0.1, 0.6]), seq=np.array([7, 7, 8]))
    np.testing.assert_allclose(ref.scores, [0.6, 0.5])
    np.testing.assert_array_equal(ref.seq, [8, 7])


def test_dataset_is_fifo_and_round_trips():
    d = SegmentDataset(capacity=4)
    seg = _segments(6)
    d.add(seg, np.arange(6) % 4, np.eye(6, 3, dtype=np.float32), np.arange(6, dtype=np.float32), np.arange(6))
    assert len(d) == 4
    kept = d.states[d.indices()]
    np.testing.assert_array_equal(kept[:, 0, 0], [2, 3, 4, 5])  # the oldest two went out first
    np.testing.assert_array_equal(d.scores[d.indices()], [2, 3, 4, 5])
    other = SegmentDataset(capacity=4)
    other.load_state_dict(d.state_dict())
    np.testing.assert_array_equal(other.states[other.indices()], kept)
    train, val = d.split(0.25, np.random.default_rng(0), min_val=1)
    assert len(train) + len(val) == 4 and not set(d.seq[train]) & set(d.seq[val])


def test_state_tree_round_trip(tmp_path):
    tree = {"a": np.arange(3), "b": {"c": 1.5, "d": [np.ones((2, 2)), "x", None]}, "e": True}
    save_tree(tree, tmp_path / "s")
    back = load_tree(tmp_path / "s")
    np.testing.assert_array_equal(back["a"], tree["a"])
    np.testing.assert_array_equal(back["b"]["d"][0], np.ones((2, 2)))
    assert back["b"]["c"] == 1.5 and back["b"]["d"][1:] == ["x", None] and back["e"] is True


def test_segment_minibatch_pairs_are_all_unordered_pairs_of_distinct_segments():
    from methods.mvr.trainer import segment_batch_pairs

    rng = np.random.default_rng(0)
    i, j = segment_batch_pairs(100, 24, rng)
    chosen = np.unique(np.concatenate([i, j]))
    assert len(chosen) == 24 and len(i) == 24 * 23 // 2
    assert np.all(i != j)
    assert len({(min(a, b), max(a, b)) for a, b in zip(i, j, strict=True)}) == len(i)  # each pair once
    i, j = segment_batch_pairs(5, 24, rng)  # fewer segments than asked: all of them
    assert sorted(np.unique(np.concatenate([i, j]))) == [0, 1, 2, 3, 4] and len(i) == 10


def test_fit_settings_follow_the_config_and_cpu_fits_run_on_one_thread(monkeypatch):
    from methods.mvr.trainer import FitSettings, fit
    from runtime.config import resolve_config

    cfg = resolve_config({"method": "mvr", "mvr.segments_per_batch": "6", "mvr.max_epochs": "2",
                          "mvr.pairs_per_epoch": "512", "mvr.lr": "1e-3"}, paper_budget=1000)
    s = FitSettings.from_config(cfg.mvr, device="cpu", use_reg=False)
    assert (s.segments_per_batch, s.max_epochs, s.pairs_per_epoch, s.lr, s.use_reg) == (6, 2, 512, 1e-3, False)
    rng = np.random.default_rng(0)
    data = SegmentDataset(50)
    data.add(rng.normal(size=(40, 4, 3)).astype(np.float32), np.zeros(40, int),
             rng.normal(size=(40, 8)).astype(np.float32), rng.normal(size=40).astype(np.float32), np.arange(40))
    model = RelevanceModel(3, hidden=16, embed_dim=8)
    opt = torch.optim.AdamW(model.parameters(), lr=1e-3)
    threads: list[int] = []
    step = opt.step

    def counting_step(*a, **k):
        threads.append(torch.get_num_threads())
        return step(*a, **k)

    monkeypatch.setattr(opt, "step", counting_step)
    before = torch.get_num_threads()
    out = fit(model, opt, data, s, rng)
    assert set(threads) == {1} and torch.get_num_threads() == before
    assert len(threads) == out["epochs"] * (512 // 256)  # steps per epoch = pairs_per_epoch / batch_pairs


@pytest.mark.parametrize("n_train, segments_per_batch, expected", [
    (6, 24, 1),      # 15 distinct pairs, all in one step
    (100, 24, 18),   # 4950 distinct pairs / 276 per step
    (1000, 24, 50),  # 12,800 / 256: the paper-size epoch
    (10, 0, 1),      # independent pairs: 45 distinct < 256 per step
    (1000, 0, 50),
])
def test_an_epoch_is_at_most_one_pass_over_the_distinct_pairs(n_train, segments_per_batch, expected):
    from methods.mvr.trainer import FitSettings, steps_per_epoch

    assert steps_per_epoch(n_train, FitSettings(segments_per_batch=segments_per_batch)) == expected


@pytest.mark.skipif(torch.cuda.is_available(), reason="checks the message on a machine without CUDA")
def test_asking_for_cuda_without_it_names_the_key(capsys, tmp_path):
    from harness.cli import main

    rc = main(["run", "--method", "mvr", "--backbone", "synthetic", "--task", "push", "--steps", "1000",
               "--set", "mvr.device=cuda", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert rc == 2 and "mvr.device='cuda'" in err and "CUDA is not available" in err, err
    assert not any(tmp_path.iterdir())  # no stub run directory left behind


def test_no_reg_sparse_drops_l_reg_and_trains_on_the_sparse_task_reward() -> None:
    from methods.mvr.method import variant_spec
    from runtime.config import resolve_config
    from runtime.run_parts import build_method
    from tasks import get_task

    spec = get_task("cw10", "window-close")
    for variant, reg, sparse in (("no-reg-sparse", False, True), ("sparse", True, True), ("no-reg", False, False),
                                 (None, True, False)):
        m = build_method(resolve_config({"method": "mvr", "variant": variant, "steps": 100}), spec)
        assert (variant_spec(variant).use_reg, m.shape.sparse_task_reward) == (reg, sparse), variant
