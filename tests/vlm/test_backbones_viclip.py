"""ViCLIP: official sizes and key names, both checkpoint layouts, tokenizer, preprocessing, batching."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch

from vlm.backbones import make_backbone
from vlm.backbones.checkpoint import StateDictMismatchError
from vlm.backbones.preprocessing import IMAGENET_MEAN, IMAGENET_STD, viclip_preprocess
from vlm.backbones.tokenizer import ClipBPETokenizer, find_bpe_vocab
from vlm.backbones.viclip import VICLIP_B, VICLIP_L, ViCLIPConfig, build_viclip, count_parameters

needs_vocab = pytest.mark.skipif(find_bpe_vocab() is None, reason="CLIP BPE vocab not found (pip install --no-deps "
                                 "open-clip-torch, or set MVR_HARNESS_CLIP_BPE)")

TINY = ViCLIPConfig(image_size=32, patch_size=8, vision_width=32, vision_layers=2, vision_heads=4, embed_dim=16,
                    text_width=32, text_layers=2, text_heads=4)


def expected_keys(cfg: ViCLIPConfig) -> set[str]:
    """The official key set, written from ViCLIP's released architecture (InternVideo), not from our module tree."""
    block = ["attn.in_proj_weight", "attn.in_proj_bias", "attn.out_proj.weight", "attn.out_proj.bias",
             "ln_1.weight", "ln_1.bias", "mlp.c_fc.weight", "mlp.c_fc.bias", "mlp.c_proj.weight", "mlp.c_proj.bias",
             "ln_2.weight", "ln_2.bias"]
    keys = {"temp"}
    v = "vision_encoder."
    keys |= {v + k for k in ["conv1.weight", "class_embedding", "positional_embedding", "temporal_positional_embedding",
                             "ln_pre.weight", "ln_pre.bias", "ln_post.weight", "ln_post.bias", "proj"]}
    keys |= {f"{v}transformer.resblocks.{i}.{b}" for i in range(cfg.vision_layers) for b in block}
    t = "text_encoder."
    keys |= {t + k for k in ["token_embedding.weight", "positional_embedding", "ln_final.weight", "ln_final.bias",
                             "text_projection"]}
    keys |= {f"{t}transformer.resblocks.{i}.{b}" for i in range(cfg.text_layers) for b in block}
    return keys


def test_full_size_viclip_l_has_official_parameter_count_keys_and_shapes() -> None:
    model = build_viclip(VICLIP_L, device="meta")
    # 303,974,400 vision + 123,615,744 text + 1 temperature: "about 428M" (the paper's ViCLIP-L).
    assert count_parameters(model) == 427_590_145
    sd = model.state_dict()
    assert set(sd) == expected_keys(VICLIP_L)
    shapes = {
        "vision_encoder.conv1.weight": (1024, 3, 1, 14, 14),
        "vision_encoder.positional_embedding": (257, 1024),
        "vision_encoder.temporal_positional_embedding": (1, 8, 1024),
        "vision_encoder.proj": (1024, 768),
        "vision_encoder.transformer.resblocks.23.attn.in_proj_weight": (3072, 1024),
        "text_encoder.token_embedding.weight": (49408, 768),
        "text_encoder.positional_embedding": (32, 768),
        "text_encoder.text_projection": (768, 768),
        "temp": (),
    }
    assert {k: tuple(sd[k].shape) for k in shapes} == shapes


def test_full_size_viclip_b_sizes() -> None:
    model = build_viclip(VICLIP_B, device="meta")
    assert count_parameters(model) == 149_603_841
    sd = model.state_dict()
    assert set(sd) == expected_keys(VICLIP_B)
    assert tuple(sd["vision_encoder.conv1.weight"].shape) == (768, 3, 1, 16, 16)
    assert tuple(sd["vision_encoder.positional_embedding"].shape) == (197, 768)
    assert tuple(sd["vision_encoder.proj"].shape) == (768, 512)
    assert tuple(sd["text_encoder.text_projection"].shape) == (512, 512)


def test_attention_matches_torch_multihead_attention_with_the_same_weights() -> None:
    from vlm.backbones.viclip import SelfAttention

    torch.manual_seed(0)
    ours, ref = SelfAttention(16, 4), torch.nn.MultiheadAttention(16, 4, batch_first=True)
    ref.load_state_dict(ours.state_dict())  # same names and shapes as nn.MultiheadAttention
    x = torch.randn(3, 5, 16)
    mask = torch.full((5, 5), float("-inf")).triu(1)
    with torch.no_grad():
        torch.testing.assert_close(ours(x), ref(x, x, x, need_weights=False)[0])
        torch.testing.assert_close(ours(x, causal=True), ref(x, x, x, need_weights=False, attn_mask=mask)[0])


def test_preprocessing_uses_imagenet_statistics() -> None:
    frames = torch.zeros(1, 8, 32, 32, 3, dtype=torch.uint8)
    frames[..., 0], frames[..., 1], frames[..., 2] = 255, 128, 0
    x = viclip_preprocess(frames, image_size=32)
    assert x.shape == (1, 3, 8, 32, 32)
    want = [(1.0 - IMAGENET_MEAN[0]) / IMAGENET_STD[0], (128 / 255 - IMAGENET_MEAN[1]) / IMAGENET_STD[1],
            (0.0 - IMAGENET_MEAN[2]) / IMAGENET_STD[2]]
    torch.testing.assert_close(x[0, :, 0, 0, 0], torch.tensor(want), atol=1e-6, rtol=0)
    assert IMAGENET_MEAN == (0.485, 0.456, 0.406) and IMAGENET_STD == (0.229, 0.224, 0.225)
    # other sizes are resized to the model's input
    assert viclip_preprocess(torch.zeros(2, 8, 48, 40, 3, dtype=torch.uint8), 32).shape == (2, 3, 8, 32, 32)


@needs_vocab
def test_tokenizer_pads_and_truncates_to_32() -> None:
    tok = ClipBPETokenizer(context_length=32)
    assert tok.vocab_size == 49408 and (tok.sot_id, tok.eot_id) == (49406, 49407)
    short = tok.tokenize(["a robot arm closing a window"])
    assert short.shape == (1, 32) and short.dtype == np.int64
    assert short[0, :8].tolist() == [49406, 320, 8797, 4793, 7101, 320, 4879, 49407]
    assert (short[0, 8:] == 0).all()
    long = tok.tokenize(["close the window " * 20])
    assert long.shape == (1, 32) and long[0, 0] == 49406 and long[0, -1] == 49407 and (long[0] != 0).all()
    assert tok.decode(short[0]) == "a robot arm closing a window"
    assert tok.tokenize("HELLO   World").tolist() == tok.tokenize("hello world").tolist()
    # the literal special tokens map to their ids, as in the official tokenizer (not BPE-split)
    assert tok.encode("a <|startoftext|>robot<|EndOfText|>") == [320, 49406, 8797, 49407]


def _tiny_backbone(weights: str | None = None, **kw: object):  # noqa: ANN202
    return make_backbone("viclip-b", weights=weights, config=TINY, random_weights=weights is None, batch_size=2, **kw)


@needs_vocab
@pytest.mark.parametrize("layout", ["internvideo-pth", "hf-safetensors"])
def test_official_layouts_load_and_reproduce_embeddings(tmp_path, layout: str) -> None:
    torch.manual_seed(0)
    src = _tiny_backbone()
    sd = {k: v.clone() for k, v in src.model.state_dict().items()}
    if layout == "internvideo-pth":
        path = tmp_path / "ViClip-InternVid-10M-FLT.pth"
        torch.save({"model": sd, "epoch": 3}, path)  # the InternVideo file nests the weights under "model"
    else:
        from safetensors.torch import save_file

        path = tmp_path / "model.safetensors"
        save_file({k: v.contiguous() for k, v in sd.items()}, str(path))
    torch.manual_seed(123)  # different random init: only the loaded weights can make the outputs agree
    loaded = _tiny_backbone(str(path))
    clips = np.random.default_rng(0).integers(0, 256, (3, 8, 32, 32, 3), dtype=np.uint8)
    prompts = ["a robot closing a window", "a humanoid running"]
    v0, v1 = src.encode_video(clips), loaded.encode_video(clips)
    t0, t1 = src.encode_text(prompts), loaded.encode_text(prompts)
    np.testing.assert_allclose(v1, v0, atol=1e-5)
    np.testing.assert_allclose(t1, t0, atol=1e-5)
    assert v1.shape == (3, 16) and t1.shape == (2, 16)
    np.testing.assert_allclose(np.linalg.norm(v1, axis=1), 1.0, atol=1e-5)
    np.testing.assert_allclose(loaded.similarity(v1, t1[0]), v1 @ t1[0], atol=1e-6)


@needs_vocab
def test_checkpoint_with_missing_or_unexpected_keys_names_them(tmp_path) -> None:
    src = _tiny_backbone()
    sd = dict(src.model.state_dict())
    del sd["vision_encoder.ln_post.bias"]
    sd["text_encoder.extra_head.weight"] = torch.zeros(2)
    path = tmp_path / "bad.pth"
    torch.save({"model": sd}, path)
    with pytest.raises(StateDictMismatchError) as err:
        _tiny_backbone(str(path))
    msg = str(err.value)
    assert "vision_encoder.ln_post.bias" in msg and "text_encoder.extra_head.weight" in msg
    assert err.value.missing == ["vision_encoder.ln_post.bias"]
    assert err.value.unexpected == ["text_encoder.extra_head.weight"]
    wrong = replace(TINY, vision_width=64, vision_heads=4)  # same keys, other shapes
    torch.save({"model": build_viclip(wrong).state_dict()}, path)
    with pytest.raises(StateDictMismatchError, match="shape mismatches"):
        _tiny_backbone(str(path))


@needs_vocab
def test_video_encoding_is_batched_order_sensitive_and_needs_8_frames() -> None:
    torch.manual_seed(1)
    bb = _tiny_backbone()
    assert (bb.frames_per_clip, bb.image_size, bb.embed_dim) == (8, 32, 16)
    clips = np.random.default_rng(1).integers(0, 256, (5, 8, 32, 32, 3), dtype=np.uint8)
    whole = bb.encode_video(clips)
    bb.batch_size = 5
    np.testing.assert_allclose(bb.encode_video(clips), whole, atol=1e-5)  # batch size does not change results
    np.testing.assert_allclose(bb.encode_video(clips[2:3]), whole[2:3], atol=1e-5)
    # Joint attention is order-blind except through the temporal positional embedding:
    temporal = bb.model.vision_encoder.temporal_positional_embedding
    with torch.no_grad():
        temporal.normal_(std=1.0)
    ordered, flipped = bb.encode_video(clips), bb.encode_video(clips[:, ::-1].copy())
    assert np.abs(flipped - ordered).max() > 1e-2
    with torch.no_grad():
        temporal.zero_()
    np.testing.assert_allclose(bb.encode_video(clips[:, ::-1].copy()), bb.encode_video(clips), atol=1e-5)
    with pytest.raises(ValueError, match="exactly 8 frames"):
        bb.encode_video(clips[:, :4])
    with pytest.raises(ValueError, match="uint8"):
        bb.encode_video(clips.astype(np.float32))
    assert not torch.is_grad_enabled() or not any(p.requires_grad for p in bb.model.parameters())


@needs_vocab
def test_prompt_embedding_is_computed_once(monkeypatch) -> None:
    bb = _tiny_backbone()
    calls = []
    original = bb.encode_text
    monkeypatch.setattr(bb, "encode_text", lambda texts: calls.append(list(texts)) or original(texts))
    a = bb.prompt_embedding("close the window")
    b = bb.prompt_embedding("close the window")
    assert calls == [["close the window"]] and np.array_equal(a, b)
