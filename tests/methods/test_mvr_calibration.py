"""MVR's calibration (issue 31): the code's temperature, score scale, clip and minimum updates, against hand-computed
values; the paper-literal variant reproducing the earlier numbers; and a fit at a real VLM's score range that orders
states and hands the agent a usable reward (where the paper-literal calibration does not)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from methods.mvr.data import ReferenceSet, SegmentDataset
from methods.mvr.relevance import RelevanceModel, matching_loss
from methods.mvr.reward import TabulatedReward, direct_r_vlm, reward_floor
from methods.mvr.trainer import FitSettings, fit
from runtime.config import resolve_config


def test_the_defaults_are_the_codes_and_fit_settings_agree_with_the_config() -> None:
    m = resolve_config({"method": "mvr", "steps": 100}).mvr
    assert (m.temperature, m.score_scale, m.reward_clip, m.min_updates, m.max_epochs) == (0.1, 100.0, 5.0, 10_000,
                                                                                         10_000)
    s = FitSettings()
    assert (s.temperature, s.score_scale, s.min_updates, s.max_epochs) == (0.1, 100.0, 10_000, 10_000)
    literal = resolve_config({"method": "mvr", "variant": "paper-literal", "steps": 100}).mvr
    assert (literal.temperature, literal.score_scale, literal.reward_clip, literal.min_updates,
            literal.max_epochs) == (1.0, 1.0, 0.0, 0, 50)
    # the variant's values are a preset: --set still wins, and config.json records what ran
    mixed = resolve_config({"method": "mvr", "variant": "paper-literal", "mvr.temperature": 0.5, "steps": 100})
    assert (mixed.mvr.temperature, mixed.mvr.score_scale) == (0.5, 1.0)
    sparse = resolve_config({"method": "mvr", "variant": "paper-literal-sparse", "steps": 100})
    assert sparse.mvr.temperature == 1.0


def test_the_temperature_enters_eq9_exactly() -> None:
    # f_ref = (0.2, -0.1), f(s) = 0.3, tau = 0.1: mean(log sigma(1), log sigma(4))
    want = 0.5 * (math.log(1 / (1 + math.exp(-1.0))) + math.log(1 / (1 + math.exp(-4.0))))
    assert want == pytest.approx(-0.1657058, abs=1e-7)
    ref = np.array([0.2, -0.1])
    assert direct_r_vlm(np.array([0.3]), ref, 0.1)[0] == pytest.approx(want, abs=1e-12)
    assert TabulatedReward(ref, 4097, 0.1)(np.array([0.3]))[0] == pytest.approx(want, abs=1e-6)
    # tau = 1 (the paper's text): mean(log sigma(0.1), log sigma(0.4))
    literal = 0.5 * (math.log(1 / (1 + math.exp(-0.1))) + math.log(1 / (1 + math.exp(-0.4))))
    assert TabulatedReward(ref, 4097)(np.array([0.3]))[0] == pytest.approx(literal, abs=1e-7)


def test_the_clip_bounds_each_reference_term_of_w_times_r_vlm() -> None:
    # w = 1, clip 0.5: each term floored at -0.5; f(s) = -0.5 against (0.2, -0.1), tau 0.1: log sigma(-7), log
    # sigma(-4) are both below -0.5, so w * r_VLM = -0.5; at f(s) = 0.3 the terms are -0.31 and -0.018: unclipped
    floor = reward_floor(1.0, 0.5)
    assert floor == -0.5 and reward_floor(0.1, 5.0) == -50.0
    assert reward_floor(0.1, 0.0) == -math.inf and reward_floor(0.0, 5.0) == -math.inf
    table = TabulatedReward(np.array([0.2, -0.1]), 4097, 0.1, floor)
    assert table(np.array([-0.5]))[0] == pytest.approx(-0.5, abs=1e-6)
    # one term clipped: f(s) = 0.15 -> log sigma(-0.5) = -0.974 floored to -0.5, log sigma(2.5) = -0.0789
    half = 0.5 * (-0.5 + math.log(1 / (1 + math.exp(-2.5))))
    assert table(np.array([0.15]))[0] == pytest.approx(half, abs=1e-4)


def test_the_method_tabulates_with_the_configured_temperature_and_clip() -> None:
    from runtime.run_parts import build_method
    from tasks import get_task

    task = get_task("cw10", "window-close")
    cfg = resolve_config({"method": "mvr", "steps": 100, "mvr.weight": 1.0, "mvr.reward_clip": 0.5,
                          "mvr.hidden": 16, "mvr.embed_dim": 8})
    m = build_method(cfg, task)
    rng = np.random.default_rng(0)
    states = rng.normal(size=(3, 4, task.obs_dim)).astype(np.float32)
    m.reference.update(states, np.array([0.3, 0.2, 0.1]), np.arange(3))
    m.refresh()
    obs = rng.normal(size=(5, task.obs_dim)).astype(np.float32)
    f_ref = m.f(m.reference.flat_states()).astype(np.float64)
    want = np.maximum(-np.logaddexp(0.0, -(m.f(obs)[:, None] - f_ref[None, :]) / 0.1), -0.5).mean(1)
    np.testing.assert_allclose(m.reward(obs), want, atol=1e-5)


def test_matching_loss_divides_f_differences_by_the_temperature() -> None:
    fi, fj = torch.tensor([0.3]), torch.tensor([0.1])
    pi, pj = torch.tensor([0.22]), torch.tensor([0.21])
    h = 1 / (1 + math.exp(-100 * 0.01))  # sigma(100 * (0.22 - 0.21)) = sigma(1)
    d = 0.2 / 0.1
    want = -(h * math.log(1 / (1 + math.exp(-d))) + (1 - h) * math.log(1 / (1 + math.exp(d))))
    assert float(matching_loss(fi, fj, pi, pj, 100.0, 0.1)) == pytest.approx(want, rel=1e-6)


def _golden_data() -> tuple[SegmentDataset, np.ndarray]:
    rng = np.random.default_rng(7)
    n, t, d = 40, 8, 6
    states = rng.normal(size=(n, t, d)).astype(np.float32)
    scores = (np.tanh(states.mean((1, 2))) + 0.05 * rng.normal(size=n)).astype(np.float32)
    emb = rng.normal(size=(n, 4)).astype(np.float32)
    data = SegmentDataset(n)
    data.add(states, np.zeros(n), emb, scores, np.arange(n))
    return data, states


def test_the_paper_literal_variant_reproduces_the_earlier_fit_to_the_digit() -> None:
    # numbers of this fit with the code as it was before the calibration existed (commit 67117c9)
    data, states = _golden_data()
    torch.manual_seed(3)
    model = RelevanceModel(6, hidden=32, embed_dim=16)
    opt = torch.optim.AdamW(model.parameters(), lr=5e-4, weight_decay=1e-3)
    cfg = resolve_config({"method": "mvr", "variant": "paper-literal", "steps": 100})
    s = FitSettings.from_config(cfg.mvr, segments_per_batch=8, pairs_per_epoch=2560, max_epochs=12, patience=3,
                                val_fraction=0.1, device="cpu")
    out = fit(model, opt, data, s, np.random.default_rng(11))
    assert (out["epochs"], out["best_epoch"], out["gradient_steps"]) == (12, 9, 120)
    assert out["val_loss"] == pytest.approx(1.1927052736282349, abs=1e-6)
    with torch.no_grad():
        f = model(torch.from_numpy(states[:5, 0])).numpy()
    np.testing.assert_allclose(f, [0.110741, 0.1345395, 0.1184218, -0.2947456, 0.2504424], atol=2e-6)
    table = TabulatedReward(f[:3], 4097, cfg.mvr.temperature, reward_floor(cfg.mvr.weight, cfg.mvr.reward_clip))
    np.testing.assert_allclose(table(np.array([-0.5, 0.0, 0.3])), [-1.0512606, -0.7556126, -0.6077658], atol=2e-6)


def test_early_stopping_waits_for_the_minimum_updates_over_all_fits() -> None:
    data, _ = _golden_data()
    def run(min_updates: int, done: int) -> dict:
        torch.manual_seed(0)
        model = RelevanceModel(6, hidden=32, embed_dim=16)
        opt = torch.optim.AdamW(model.parameters(), lr=5e-3)
        s = FitSettings(segments_per_batch=8, pairs_per_epoch=2560, max_epochs=30, patience=1, val_fraction=0.1,
                        min_updates=min_updates, device="cpu")
        return fit(model, opt, data, s, np.random.default_rng(0), done)

    # 10 steps an epoch; patience 1 stops at the first epoch without improvement, once 250 updates are done
    free = run(0, 0)
    assert free["epochs"] < 30
    held = run(250, 0)
    assert held["epochs"] >= 25 and held["gradient_steps"] == 10 * held["epochs"]
    later = run(250, 250)  # an earlier fit already did the minimum: early stopping from the first epoch
    assert later["epochs"] == free["epochs"]
    never = run(10**6, 0)  # the minimum out of reach: max_epochs ends the fit, with the last weights
    assert never["epochs"] == 30 and math.isfinite(never["val_loss"])


def test_the_fitted_update_count_survives_a_checkpoint() -> None:
    from runtime.run_parts import build_method
    from tasks import get_task

    task = get_task("cw10", "push")
    cfg = resolve_config({"method": "mvr", "steps": 100, "mvr.hidden": 16, "mvr.embed_dim": 8})
    a = build_method(cfg, task)
    a.fit_updates = 1234
    b = build_method(cfg, task)
    b.load_state_dict(a.state_dict())
    assert b.fit_updates == 1234
    old = a.state_dict()
    del old["fit_updates"]  # a checkpoint written before min_updates existed
    b.load_state_dict(old)
    assert b.fit_updates == 0


def _viclip_like(span: float, seed: int = 0, variant: str | None = None) -> tuple[float, float, float]:
    """(held-out Spearman of f with progress, w * r_VLM spread high - low progress, sd of f) of the shipped
    default fit (or ``variant``'s) on segments scored 0.20 + span * progress + noise, at MVR's default weight 0.1.

    Segments of 2 states: each of the default fit's 10,000+ updates passes 24 segments' states through the
    512-wide model, so the segment length sets most of this test's time; the claim is about the score range."""
    rng = np.random.default_rng(seed)
    dim, t, n = 8, 2, 240
    u = rng.normal(size=dim)
    u /= np.linalg.norm(u)

    def segments(count: int) -> tuple[np.ndarray, np.ndarray]:
        centres = rng.normal(size=(count, 1, dim))
        s = (centres + 0.05 * rng.normal(size=(count, t, dim))).astype(np.float32)
        return s, 0.5 * (1 + np.tanh(s @ u)).mean(1)  # progress in [0, 1]

    states, progress = segments(n)
    psi = (0.20 + span * progress + 0.05 * span * rng.normal(size=n)).astype(np.float32)
    emb = np.stack([psi, np.sqrt(1 - psi**2) * np.cos(np.pi / 2 * progress),
                    np.sqrt(1 - psi**2) * np.sin(np.pi / 2 * progress)], 1).astype(np.float32)
    data = SegmentDataset(n)
    data.add(states, np.zeros(n), emb, psi, np.arange(n))
    ref = ReferenceSet(10)
    ref.update(states, psi, np.arange(n))
    cfg = resolve_config({"method": "mvr", "variant": variant, "steps": 100}).mvr
    torch.manual_seed(seed)
    model = RelevanceModel(dim, cfg.hidden, cfg.embed_dim)
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    fit(model, opt, data, FitSettings.from_config(cfg, device="cpu"), rng)
    test_states, test_progress = segments(300)
    with torch.no_grad():
        f_test = model(torch.from_numpy(test_states)).numpy().astype(np.float64)
        f_ref = model(torch.from_numpy(ref.flat_states())).numpy().astype(np.float64)
    r = cfg.weight * np.maximum(-np.logaddexp(0.0, -(f_test.reshape(-1)[:, None] - f_ref[None, :]) / cfg.temperature),
                                -cfg.reward_clip / cfg.weight).mean(1).reshape(f_test.shape)
    per_seg = r.mean(1)
    lo, hi = np.quantile(test_progress, [0.2, 0.8])
    spread = float(per_seg[test_progress >= hi].mean() - per_seg[test_progress <= lo].mean())
    ranks = lambda x: np.argsort(np.argsort(x))  # noqa: E731
    rho = float(np.corrcoef(ranks(f_test.mean(1)), ranks(test_progress))[0, 1])
    return rho, spread, float(f_test.std())


@pytest.mark.slow
def test_at_a_real_vlms_score_range_the_default_fit_orders_states_and_shapes_with_weight() -> None:
    rho, spread, sd = _viclip_like(0.04)
    msg = f"scores 0.20..0.24: held-out Spearman {rho:.3f}, w*r_VLM spread {spread:.4f} a step, sd(f) {sd:.3f}"
    print(msg)
    assert rho >= 0.6 and spread >= 0.1, msg
    # the same data at the paper-literal calibration: f still orders states, but hands the agent almost nothing
    rho_l, spread_l, sd_l = _viclip_like(0.04, variant="paper-literal")
    msg = f"{msg}; paper-literal: Spearman {rho_l:.3f}, spread {spread_l:.4f}, sd(f) {sd_l:.3f}"
    print(msg)
    assert spread_l < 0.01 and sd_l < 0.05, msg


def _without(d: dict, *keys: str) -> dict:
    """A config dict as written before ``keys`` existed (dotted keys removed)."""
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in d.items()}
    for key in keys:
        section, name = key.split(".")
        out[section].pop(name)
    return out


NEW_MVR = ("mvr.temperature", "mvr.reward_clip", "mvr.min_updates")
NEW_VLM = ("synthetic.offset", "synthetic.span", "synthetic.clip_angle")


def test_run_ids_change_only_where_behaviour_did() -> None:
    from runtime.config import to_dict
    from runtime.runs import config_digest

    def cfg(**sets: object) -> dict:
        return to_dict(resolve_config({"steps": 1000, "task": "push", **sets}))

    # task-only, VLM-RM on a real backbone: the instrument's new options are not theirs, ids unchanged
    for sets in ({"method": "task-only"}, {"method": "roboclip"}):
        now = cfg(**sets)
        assert config_digest(now) == config_digest(_without(now, *NEW_VLM)), sets
    # an MVR run on the 0..1 instrument at the paper-literal calibration, set explicitly (the oracle grids): the id
    # of the same run made before these options existed
    earlier = {"method": "mvr", "vlm.backbone": "synthetic", "synthetic.offset": 0.0, "synthetic.span": 1.0,
               "synthetic.clip_angle": 0.0, "mvr.temperature": 1.0, "mvr.score_scale": 1.0,
               "mvr.reward_clip": 0.0, "mvr.min_updates": 0, "mvr.max_epochs": 50}
    old = cfg(**earlier)
    assert config_digest(old) == config_digest(_without(old, *NEW_MVR, *NEW_VLM))
    # the defaults are other runs: MVR's calibration and the instrument's cosine units
    default = cfg(method="mvr", **{"vlm.backbone": "synthetic"})
    assert config_digest(default) != config_digest(old)
    units_only = cfg(**{**earlier, "synthetic.offset": 0.20, "synthetic.span": 0.04,
                        "synthetic.clip_angle": 90.0})
    assert config_digest(units_only) != config_digest(old)
    # VLM-RM at its earlier weight and raw fit: the earlier id; its new defaults: a new one
    vlm_rm = cfg(method="vlm-rm", **{"vlm_rm.weight": 0.1, "vlm_rm.standardize_targets": False})
    assert config_digest(vlm_rm) == config_digest(_without(vlm_rm, "vlm_rm.standardize_targets"))
    assert config_digest(cfg(method="vlm-rm")) != config_digest(vlm_rm)
