"""The synthetic instrument (bias and noise exactly as configured, labelled everywhere) and the backbone registry."""

from __future__ import annotations

import numpy as np
import pytest

from core.registry import UnknownNameError
from vlm.backbones import BACKBONES, DEFAULT_CLIP, backbone_factory, make_backbone
from vlm.backbones.synthetic import LABEL


def progress(states: np.ndarray) -> np.ndarray:
    """Ground-truth progress of the test task: the first observation coordinate."""
    return states[..., 0]


class FakeTask:
    progress = staticmethod(progress)


def segments(b: int = 4, t: int = 64, dim: int = 3, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(0, 1, (b, t, dim))


UNIT = {"scale": 1.0, "offset": 0.0, "clip_angle": 0.0}
"""The instrument in its earlier units: scores 0..1 plus the bias, embeddings from the score alone."""


def test_default_scores_are_in_a_real_vlms_units() -> None:
    # score = 0.20 + 0.04 * mean progress + bias: a video-text cosine, bias in the same units
    bb = make_backbone("synthetic", task=FakeTask(), view_bias={"az000": 0.008, "az180": -0.004}, default_bias=0.002)
    s = segments()
    emb, score = bb.encode_states(s, ["az000", "az180", "az090", "az000"])
    want = 0.20 + 0.04 * s[..., 0].mean(axis=1) + np.array([0.008, -0.004, 0.002, 0.008])
    np.testing.assert_allclose(score, want, rtol=1e-6)
    assert score.dtype == np.float32 and emb.shape == (4, 3)
    # embeddings: unit vectors whose cosine with the prompt is the score
    np.testing.assert_allclose(np.linalg.norm(emb, axis=1), 1.0, atol=1e-6)
    np.testing.assert_allclose(bb.similarity(emb, bb.prompt_embedding("close the window")), want, atol=1e-6)
    _, one_view = bb.encode_states(s, "az180")
    np.testing.assert_allclose(one_view, 0.20 + 0.04 * s[..., 0].mean(axis=1) - 0.004, rtol=1e-6)


def test_clip_cosines_follow_content_by_the_clip_angle() -> None:
    # no progress against full progress, no bias: text cosines 0.20 and 0.24, content angles 0 and 90 degrees,
    # so their clip cosine is 0.20 * 0.24 + sqrt(1 - 0.20^2) * sqrt(1 - 0.24^2) * cos(90 deg) = 0.048
    bb = make_backbone("synthetic", task=FakeTask())
    s = np.zeros((3, 4, 2))
    s[1, :, 0], s[2, :, 0] = 1.0, 0.5
    emb, score = bb.encode_states(s, "v")
    np.testing.assert_allclose(score, [0.20, 0.24, 0.22], rtol=1e-6)
    assert float(emb[0] @ emb[1]) == pytest.approx(0.048, abs=1e-6)
    half = 0.20 * 0.22 + np.sqrt(1 - 0.20**2) * np.sqrt(1 - 0.22**2) * np.cos(np.deg2rad(45))
    assert float(emb[0] @ emb[2]) == pytest.approx(half, abs=1e-6)
    # the view bias moves the text cosine only, not the content angle
    biased = make_backbone("synthetic", task=FakeTask(), view_bias={"b": 0.01}).encode_states(s, "b")[0]
    assert float(biased[1] @ bb.prompt_embedding("x")) == pytest.approx(0.25, abs=1e-6)
    angle = np.arctan2(biased[:, 2], biased[:, 1])
    np.testing.assert_allclose(np.rad2deg(angle), [0.0, 90.0, 45.0], atol=1e-4)


def test_the_earlier_units_stay_selectable() -> None:
    bb = make_backbone("synthetic", task=FakeTask(), view_bias={"az000": 0.2, "az180": -0.1}, default_bias=0.05,
                       embed_dim=2, **UNIT)
    s = segments()
    emb, score = bb.encode_states(s, ["az000", "az180", "az090", "az000"])
    want = s[..., 0].mean(axis=1) + np.array([0.2, -0.1, 0.05, 0.2])
    np.testing.assert_allclose(score, want, rtol=1e-6)
    # the earlier embedding: [s, sqrt(1 - s^2)], clip cosines cos(arccos s_i - arccos s_j)
    c = np.clip(want, -1, 1)
    np.testing.assert_allclose(emb, np.stack([c, np.sqrt(1 - c**2)], 1), atol=1e-6)
    with pytest.raises(ValueError, match="embed_dim >= 3"):
        make_backbone("synthetic", task=FakeTask(), embed_dim=2)
    with pytest.raises(ValueError, match="scale must be > 0"):
        make_backbone("synthetic", task=FakeTask(), scale=0.0)


def test_noise_has_the_configured_scale_and_is_seeded() -> None:
    s = np.repeat(segments(1), 20000, axis=0)
    clean = 0.20 + 0.04 * s[0, :, 0].mean() + 0.012
    a = make_backbone("synthetic", task=FakeTask(), view_bias={"v": 0.012}, noise=0.002, seed=7)
    _, score_a = a.encode_states(s, "v")
    resid = score_a - clean
    assert abs(resid.mean()) < 3 * 0.002 / np.sqrt(len(resid))
    assert resid.std() == pytest.approx(0.002, rel=0.03)
    def scores(seed: int) -> np.ndarray:
        bb = make_backbone("synthetic", task=FakeTask(), view_bias={"v": 0.012}, noise=0.002, seed=seed)
        return bb.encode_states(s, "v")[1]

    score_b = scores(7)
    np.testing.assert_array_equal(score_a, score_b)  # its own generator: same seed, same noise
    assert not np.array_equal(score_a, scores(8))


def test_scale_offset_embed_dim_and_explicit_progress() -> None:
    bb = make_backbone("synthetic", progress=progress, scale=0.5, offset=0.1, embed_dim=8)
    s = segments(2)
    emb, score = bb.encode_states(s, ["a", "b"])
    np.testing.assert_allclose(score, 0.1 + 0.5 * s[..., 0].mean(1), rtol=1e-6)
    assert emb.shape == (2, 8) and np.all(emb[:, 3:] == 0)
    assert bb.encode_text(["x", "y"]).tolist() == [[1.0] + [0.0] * 7] * 2


def test_synthetic_is_labelled_as_a_test_instrument_everywhere() -> None:
    bb = make_backbone("synthetic", task=FakeTask())
    assert LABEL == "synthetic (test instrument, not a VLM)"
    assert bb.scores_states and not bb.needs_frames and bb.frames_per_clip == 0
    assert LABEL in bb.description and LABEL in repr(bb) and bb.display_name == LABEL and bb.info()["label"] == LABEL
    assert LABEL in BACKBONES.entry("synthetic").description
    with pytest.raises(TypeError, match="reads states"):
        bb.encode_video(np.zeros((1, 8, 4, 4, 3), np.uint8))
    with pytest.raises(ValueError, match="needs a progress function"):
        make_backbone("synthetic")
    with pytest.raises(ValueError, match="has no weights"):
        make_backbone("synthetic", task=FakeTask(), weights="x.pth")


def test_registry_lists_the_backbones_and_rejects_unknown_names() -> None:
    assert BACKBONES.names() == ["viclip-l", "viclip-b", DEFAULT_CLIP, "s3d-howto100m", "synthetic"]
    assert DEFAULT_CLIP == "clip:ViT-H-14/laion2b_s32b_b79k"
    assert callable(backbone_factory("clip:ViT-B-32/openai"))  # any open_clip model/tag parses
    with pytest.raises(UnknownNameError) as err:
        make_backbone("viclip-xl")
    assert "viclip-l" in str(err.value) and "clip:<model>/<tag>" in str(err.value)
    with pytest.raises(ValueError, match="clip:<open_clip model>/<pretrained tag>"):
        backbone_factory("clip:ViT-B-32")


def test_the_null_vlm_draws_u01_per_segment_whatever_the_states() -> None:
    a = make_backbone("synthetic", task=FakeTask(), null=True, seed=4, view_bias={"az000": 0.3}, noise=0.0, **UNIT)
    b = make_backbone("synthetic", task=FakeTask(), null=True, seed=4, view_bias={"az000": 0.3}, noise=0.0, **UNIT)
    _, sa = a.encode_states(segments(500, seed=1), "az090")
    _, sb = b.encode_states(segments(500, seed=2) * 0, "az090")  # other states, same scores
    np.testing.assert_array_equal(sa, sb)
    assert 0.0 <= sa.min() and sa.max() <= 1.0 and abs(float(sa.mean()) - 0.5) < 0.05
    assert abs(np.corrcoef(sa, segments(500, seed=1)[..., 0].mean(1))[0, 1]) < 0.15
    _, biased = make_backbone("synthetic", task=FakeTask(), null=True, seed=4, view_bias={"az000": 0.3},
                              **UNIT).encode_states(segments(500, seed=1), "az000")
    np.testing.assert_allclose(biased, sa + 0.3, rtol=1e-6)  # the view bias stays
    assert a.info()["null"] and "null" in a.description
    # in the default units the same draws land on the cosine range: 0.20 + 0.04 * U(0, 1)
    c = make_backbone("synthetic", task=FakeTask(), null=True, seed=4, noise=0.0)
    np.testing.assert_allclose(c.encode_states(segments(500, seed=1), "az090")[1], 0.20 + 0.04 * sa, rtol=1e-5)


def test_the_run_config_selects_the_null_vlm() -> None:
    from core.config import ConfigError
    from runtime.config import resolve_config
    from runtime.video import VideoScorer
    from tasks import get_task

    spec = get_task("cw10", "push")
    cfg = resolve_config({"method": "mvr", "vlm.backbone": "synthetic", "synthetic.progress": "null"})
    assert VideoScorer(cfg, spec, "synthetic", None).backbone.null
    assert not VideoScorer(resolve_config({"method": "mvr"}), spec, "synthetic", None).backbone.null
    units = resolve_config({"method": "mvr", "synthetic.offset": 0.0, "synthetic.span": 1.0,
                            "synthetic.clip_angle": 0.0})
    bb = VideoScorer(units, spec, "synthetic", None).backbone
    assert (bb.offset, bb.scale, bb.clip_angle) == (0.0, 1.0, 0.0)
    bb = VideoScorer(resolve_config({"method": "mvr"}), spec, "synthetic", None).backbone
    assert (bb.offset, bb.scale, bb.clip_angle) == (0.20, 0.04, 90.0)
    with pytest.raises(ConfigError, match=r"synthetic\.span must be > 0"):
        resolve_config({"method": "mvr", "synthetic.span": 0.0})
    with pytest.raises(ConfigError, match="synthetic.progress must be one of task, null, got 'oracle'"):
        resolve_config({"method": "mvr", "synthetic.progress": "oracle"})
