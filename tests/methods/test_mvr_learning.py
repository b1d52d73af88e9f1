"""What MVR's relevance model learns from the synthetic backbone: the true order, and less view bias with L_reg.

Segments are short state sequences around random centres; the synthetic backbone scores each with a known
progress function plus a strong per-view bias, and embeds it like a real VLM (content + view identity).
"""

import numpy as np
import torch

from methods.mvr.data import SegmentDataset
from methods.mvr.relevance import RelevanceModel
from methods.mvr.trainer import FitSettings, fit
from vlm.backbones.synthetic import SyntheticBackbone

VIEWS = ("az000", "az090", "az180", "az270")
BIAS = {"az000": 0.0, "az090": 0.6, "az180": 1.2, "az270": -0.6}  # as large as the signal's whole range
DIM, T = 8, 8


def spearman(a, b):
    ra, rb = np.argsort(np.argsort(a)), np.argsort(np.argsort(b))
    return float(np.corrcoef(ra, rb)[0, 1])


def make_segments(n, rng, u):
    centres = rng.normal(size=(n, 1, DIM))
    return (centres + 0.05 * rng.normal(size=(n, T, DIM))).astype(np.float32)


def learn(use_reg, seed, bias=BIAS, n_train=200):
    rng = np.random.default_rng(seed)
    u = rng.normal(size=DIM)
    u /= np.linalg.norm(u)

    def progress(states):
        return np.tanh(states @ u)

    # the instrument in its earlier 0..1 units and MVR at the paper-literal calibration: where this property of L_reg
    # holds; at the code's calibration (tau 0.1) its advantage vanishes (benchmarks/l_reg_view_bias.py, RESULTS)
    vlm = SyntheticBackbone(progress, view_bias=bias, noise=0.02, seed=seed, view_embedding=0.5, views=VIEWS,
                            scale=1.0, offset=0.0, clip_angle=0.0, embed_dim=2)
    train_states = make_segments(n_train, rng, u)
    views = [VIEWS[i] for i in rng.integers(0, 4, n_train)]
    emb, score = vlm.encode_states(train_states, views)
    data = SegmentDataset(n_train)
    data.add(train_states, np.array([VIEWS.index(v) for v in views]), emb, score, np.arange(n_train))
    torch.manual_seed(seed)
    model = RelevanceModel(DIM, hidden=64, embed_dim=32)
    opt = torch.optim.AdamW(model.parameters(), lr=1e-3, weight_decay=1e-3)
    settings = FitSettings(batch_pairs=64, pairs_per_epoch=640, max_epochs=40, patience=5, val_fraction=0.1,
                           use_reg=use_reg, score_scale=1.0, temperature=1.0, min_updates=0)
    fit(model, opt, data, settings, rng)
    test_states = make_segments(300, rng, u)
    truth = progress(test_states).mean(1)
    with torch.no_grad():
        f_test = model(torch.from_numpy(test_states)).mean(1).numpy()
        f_train = model(torch.from_numpy(train_states)).mean(1).numpy()
    # how much of f on the training segments follows their view's bias beyond the true progress
    true_train = progress(train_states).mean(1)
    design = np.stack([true_train, np.ones(n_train)], 1)
    residual = f_train - design @ np.linalg.lstsq(design, f_train, rcond=None)[0]
    bias_corr = float(np.corrcoef(residual, [bias[v] for v in views])[0, 1]) if any(bias.values()) else 0.0
    return spearman(f_test, truth), bias_corr


def test_relevance_orders_held_out_segments_and_l_reg_reduces_view_bias():
    # the same segments and seeds with and without the view bias: the drop in held-out rank correlation is
    # what the bias costs each objective
    unbiased = {v: 0.0 for v in VIEWS}
    rho_reg, corr_reg = learn(True, 1)
    rho_noreg, corr_noreg = learn(False, 1)
    clean_reg, _ = learn(True, 1, unbiased)
    clean_noreg, _ = learn(False, 1, unbiased)
    drop_reg, drop_noreg = clean_reg - rho_reg, clean_noreg - rho_noreg
    msg = (f"held-out Spearman with L_reg {rho_reg:.3f} (unbiased views {clean_reg:.3f}, drop {drop_reg:.3f}); "
           f"without L_reg {rho_noreg:.3f} (unbiased {clean_noreg:.3f}, drop {drop_noreg:.3f}); "
           f"correlation of f's training residual with the view bias: {corr_reg:.3f} vs {corr_noreg:.3f}")
    print(msg)
    assert rho_reg >= 0.9, msg
    assert drop_reg < drop_noreg, msg
    assert rho_reg > rho_noreg, msg
