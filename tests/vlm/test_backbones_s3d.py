"""S3D HowTo100M: module names and sizes, the word-dictionary text path, checkpoint round trips, inputs in [0, 1]."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from vlm.backbones import make_backbone
from vlm.backbones.checkpoint import StateDictMismatchError
from vlm.backbones.preprocessing import s3d_preprocess
from vlm.backbones.s3d import S3DConfig, S3DWordTokenizer, build_s3d


@pytest.fixture(autouse=True)
def _plain_cpu_convs(monkeypatch: pytest.MonkeyPatch) -> None:
    """oneDNN compiles a kernel per conv shape (seconds for the ~60 tiny convs here); the plain path is instant."""
    monkeypatch.setattr(torch.backends.mkldnn, "enabled", False)


WORDS = ["robot", "close", "window", "open", "door", "the", "arm", "it's"]
TINY = S3DConfig(width=0.125, embed_dim=16, num_embeddings=len(WORDS) + 1, word_embedding_dim=8, text_hidden=32)


def test_full_size_s3d_module_names_and_parameter_count() -> None:
    model = build_s3d(device="meta")
    sd = model.state_dict()
    n_params = sum(p.numel() for p in model.parameters())
    assert n_params == 31_211_336  # 9,670,800 video (incl. fc) + 21,540,536 text
    shapes = {
        "conv1.conv1.weight": (64, 24, 2, 4, 4),  # space-to-depth: 3 x 2 x 2 x 2 = 24 input channels
        "conv_2c.conv1.weight": (192, 64, 1, 3, 3),
        "conv_2c.conv2.weight": (192, 192, 3, 1, 1),
        "gating.fc.weight": (192, 192),
        "mixed_3b.conv_b1_b.conv1.weight": (128, 96, 1, 3, 3),
        "mixed_5c.gating_b3.fc.weight": (128, 128),
        "fc.weight": (512, 1024),
        "text_module.word_embd.weight": (66250, 300),
        "text_module.fc1.weight": (2048, 300),
        "text_module.fc2.weight": (512, 2048),
    }
    assert {k: tuple(sd[k].shape) for k in shapes} == shapes
    assert "mixed_4e.conv_b2_b.bn2.running_var" in sd and "mixed_4f.conv_b0.bn1.num_batches_tracked" in sd
    blocks = {k.split(".")[0] for k in sd if k.startswith("mixed_")}
    assert blocks == {"mixed_3b", "mixed_3c", "mixed_4b", "mixed_4c", "mixed_4d", "mixed_4e", "mixed_4f", "mixed_5b",
                      "mixed_5c"}


def test_word_tokenizer_lowercases_drops_unknown_words_and_pads_to_16() -> None:
    tok = S3DWordTokenizer(WORDS, max_words=16)
    ids = tok.tokenize(["The Robot CLOSES the window, it's done!"])
    # ids are dictionary index + 1; "closes" and "done" are not in the dictionary
    assert ids.tolist() == [[6, 1, 6, 3, 8] + [0] * 11]
    assert tok.tokenize("unknown words only").tolist() == [[0] * 16]
    long = tok.tokenize(" ".join(["robot"] * 30))
    assert long.shape == (1, 16) and (long == 1).all()


def test_dictionary_file_loads_without_pickle(tmp_path) -> None:
    path = tmp_path / "s3d_dict.npy"
    np.save(path, np.array(WORDS))
    assert S3DWordTokenizer.from_file(path).tokenize("open door").tolist()[0][:2] == [4, 5]
    np.save(tmp_path / "obj.npy", np.array(WORDS, dtype=object), allow_pickle=True)
    with pytest.raises(ValueError, match="no pickled objects"):
        S3DWordTokenizer.from_file(tmp_path / "obj.npy")


def test_a_dictionary_one_longer_than_the_table_builds_and_only_its_last_word_is_refused(tmp_path) -> None:
    # HowTo100M's table holds 66,250 rows (ids 0..66,249, 0 pads); the official code accepts any dictionary
    words = [f"w{i}" for i in range(66_250)]
    path = tmp_path / "s3d_dict.npy"
    np.save(path, np.array(words))
    cfg = S3DConfig(width=0.125, embed_dim=16, word_embedding_dim=8, text_hidden=32)
    assert cfg.num_embeddings == 66_250
    bb = make_backbone("s3d-howto100m", dictionary=str(path), config=cfg, random_weights=True,
                       frames_per_clip=4, image_size=16)
    assert bb.tokenizer.tokenize("w0 w66248").tolist()[0][:2] == [1, 66_249]
    assert bb.encode_text(["w66248 w0"]).shape == (1, 16)
    with pytest.raises(ValueError, match=r"the word 'w66249' has dictionary id 66250, past the word-embedding table"):
        bb.encode_text(["close w66249"])
    # a word beyond the 16 kept is never looked up, as in the official code
    assert bb.tokenizer.tokenize(" ".join(["w0"] * 16 + ["w66249"])).shape == (1, 16)


def test_preprocessing_keeps_inputs_in_unit_range_and_crops_square() -> None:
    frames = torch.full((1, 4, 20, 30, 3), 255, dtype=torch.uint8)
    frames[:, :, :, :5] = 0  # left border, cropped away by the centre square crop
    x = s3d_preprocess(frames, image_size=16)
    assert x.shape == (1, 3, 4, 16, 16)
    assert float(x.min()) == pytest.approx(1.0, abs=1e-6)  # /255 only: no mean/std normalisation
    assert float(x.max()) == pytest.approx(1.0, abs=1e-6)


def _tiny(weights: str | None = None, **kw: object):  # noqa: ANN202
    return make_backbone("s3d-howto100m", weights=weights, words=WORDS, config=TINY, random_weights=weights is None,
                         frames_per_clip=4, image_size=16, batch_size=2, **kw)


@pytest.mark.parametrize("drop_counters", [False, True])
def test_checkpoint_round_trip_gives_the_same_embeddings(tmp_path, drop_counters: bool) -> None:
    torch.manual_seed(0)
    src = _tiny()
    with torch.no_grad():  # non-trivial BatchNorm statistics, so a wrong load would show
        for m in src.model.modules():
            if isinstance(m, torch.nn.BatchNorm3d):
                m.running_mean.uniform_(-0.1, 0.1)
                m.running_var.uniform_(0.5, 1.5)
    sd = src.model.state_dict()
    if drop_counters:  # the published file may predate BatchNorm's num_batches_tracked
        sd = {k: v for k, v in sd.items() if not k.endswith("num_batches_tracked")}
    path = tmp_path / "s3d_howto100m.pth"
    torch.save(sd, path)
    torch.manual_seed(99)
    loaded = _tiny(str(path))
    clips = np.random.default_rng(0).integers(0, 256, (3, 4, 16, 16, 3), dtype=np.uint8)
    np.testing.assert_allclose(loaded.encode_video(clips), src.encode_video(clips), atol=1e-5)
    texts = ["robot closes the window", "open the door"]
    np.testing.assert_allclose(loaded.encode_text(texts), src.encode_text(texts), atol=1e-5)
    assert loaded.frames_per_clip == 4 and loaded.embed_dim == 16


def test_mismatched_checkpoint_names_the_keys(tmp_path) -> None:
    sd = dict(_tiny().model.state_dict())
    sd.pop("mixed_5c.gating_b0.fc.bias")
    sd["text_module.fc3.weight"] = torch.zeros(1)
    path = tmp_path / "s3d.pth"
    torch.save(sd, path)
    with pytest.raises(StateDictMismatchError) as err:
        _tiny(str(path))
    assert err.value.missing == ["mixed_5c.gating_b0.fc.bias"] and err.value.unexpected == ["text_module.fc3.weight"]
    assert "mixed_5c.gating_b0.fc.bias" in str(err.value)


def test_raw_embeddings_give_the_original_dot_product() -> None:
    torch.manual_seed(2)
    raw = _tiny(normalize=False)
    clips = np.random.default_rng(2).integers(0, 256, (2, 4, 16, 16, 3), dtype=np.uint8)
    v, t = raw.encode_video(clips), raw.encode_text(["open the door"])
    with torch.inference_mode():
        ref_v = raw.model.encode_video(torch.from_numpy(clips).permute(0, 4, 1, 2, 3).float() / 255.0)
    np.testing.assert_allclose(v, ref_v.numpy(), atol=1e-5)  # [B, 3, T, H, W] in [0, 1], S3D's README
    np.testing.assert_allclose(raw.similarity(v, t), v @ t[0], rtol=1e-5)
    normed = _tiny()
    normed.model.load_state_dict(raw.model.state_dict())
    np.testing.assert_allclose(normed.encode_video(clips), v / np.linalg.norm(v, axis=1, keepdims=True), atol=1e-5)
    with pytest.raises(ValueError, match="exactly 4 frames"):
        raw.encode_video(clips[:, :2])


def test_raw_pixels_feed_s3d_the_uint8_values_as_roboclip_on_metaworld() -> None:
    torch.manual_seed(3)
    raw = _tiny(normalize=False, pixels="raw")
    clips = np.random.default_rng(3).integers(0, 256, (2, 4, 16, 16, 3), dtype=np.uint8)
    frames = torch.from_numpy(clips)
    np.testing.assert_array_equal(s3d_preprocess(frames, 16, "raw").numpy(), frames.permute(0, 4, 1, 2, 3).float())
    np.testing.assert_allclose(s3d_preprocess(frames, 16, "raw").numpy() / 255.0, s3d_preprocess(frames, 16), atol=1e-7)
    with torch.inference_mode():
        ref = raw.model.encode_video(frames.permute(0, 4, 1, 2, 3).float())  # no /255
    np.testing.assert_allclose(raw.encode_video(clips), ref.numpy(), rtol=1e-5, atol=1e-5)
    assert raw.info()["pixels"] == "raw" and _tiny().info()["pixels"] == "unit"
    with pytest.raises(ValueError, match="S3D pixels 'bytes' unknown; valid: unit, raw"):
        _tiny(pixels="bytes")
