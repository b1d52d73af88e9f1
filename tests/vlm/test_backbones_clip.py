"""CLIP through open_clip: a tiny model's checkpoint round trip, OpenAI preprocessing, mean pooling, tokenizer parity.

``import open_clip`` imports torchvision, which this project does not need (our preprocessing is plain
torch). Where torchvision is not installed, these tests put a minimal stand-in into ``sys.modules`` for
the duration of this module (test-only): a few names open_clip imports at module level, none of which
``create_model`` calls for a plain ViT CLIP. Where open_clip itself is missing, the tests skip.
"""

from __future__ import annotations

import types

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from tests.tiny_open_clip import TINY_NAME
from vlm.backbones import make_backbone
from vlm.backbones.checkpoint import StateDictMismatchError
from vlm.backbones.preprocessing import OPENAI_CLIP_MEAN, OPENAI_CLIP_STD, clip_preprocess


def test_preprocessing_is_bicubic_shorter_side_centre_crop_with_openai_statistics() -> None:
    assert OPENAI_CLIP_MEAN == (0.48145466, 0.4578275, 0.40821073)
    assert OPENAI_CLIP_STD == (0.26862954, 0.26130258, 0.27577711)
    rng = np.random.default_rng(0)
    img = torch.from_numpy(rng.integers(0, 256, (1, 40, 64, 3), dtype=np.uint8))
    got = clip_preprocess(img, 32)
    x = img.permute(0, 3, 1, 2).float() / 255
    x = F.interpolate(x, size=(32, 51), mode="bicubic", align_corners=False, antialias=True).clamp(0, 1)
    x = x[..., :, 10:42]  # centre 32 of 51 columns: round((51 - 32) / 2) = 10
    want = (x - torch.tensor(OPENAI_CLIP_MEAN).view(1, 3, 1, 1)) / torch.tensor(OPENAI_CLIP_STD).view(1, 3, 1, 1)
    assert got.shape == (1, 3, 32, 32)
    torch.testing.assert_close(got, want)
    same = torch.full((1, 32, 32, 3), 255, dtype=torch.uint8)  # already the model size: only normalised
    torch.testing.assert_close(clip_preprocess(same, 32)[0, :, 0, 0],
                               (1 - torch.tensor(OPENAI_CLIP_MEAN)) / torch.tensor(OPENAI_CLIP_STD))


def _tiny(weights: str | None = None, **kw: object):  # noqa: ANN202
    return make_backbone(f"clip:{TINY_NAME}/test", weights=weights, random_weights=weights is None, batch_size=2, **kw)


def test_checkpoint_round_trip_and_mean_pooling(open_clip: types.ModuleType, tmp_path) -> None:
    from safetensors.torch import save_file

    torch.manual_seed(0)
    src = _tiny()
    assert (src.frames_per_clip, src.pooling, src.image_size, src.embed_dim) == (1, "mean", 32, 16)
    path = tmp_path / "open_clip_model.safetensors"
    save_file({k: v.contiguous() for k, v in src.model.state_dict().items()}, str(path))
    torch.manual_seed(5)
    bb = _tiny(str(path))
    clips = np.random.default_rng(0).integers(0, 256, (3, 4, 32, 32, 3), dtype=np.uint8)
    emb = bb.encode_video(clips)
    np.testing.assert_allclose(emb, src.encode_video(clips), atol=1e-5)
    # explicit pooling: normalised mean of the normalised per-frame image embeddings
    with torch.inference_mode():
        x = clip_preprocess(torch.from_numpy(clips.reshape(12, 32, 32, 3)), 32)
        per_frame = F.normalize(src.model.encode_image(x), dim=-1).view(3, 4, -1).mean(1)
    np.testing.assert_allclose(emb, F.normalize(per_frame, dim=-1).numpy(), atol=1e-5)
    texts = ["a humanoid robot", "a robot arm closing a window"]
    with torch.inference_mode():
        ref_t = F.normalize(src.model.encode_text(open_clip.get_tokenizer(TINY_NAME)(texts)), dim=-1).numpy()
    np.testing.assert_allclose(bb.encode_text(texts), ref_t, atol=1e-5)
    assert bb.similarity(emb, ref_t[0]).shape == (3,)


def test_clip_checkpoint_with_wrong_keys_is_rejected_by_name(open_clip: types.ModuleType, tmp_path) -> None:
    sd = dict(_tiny().model.state_dict())
    sd.pop("logit_scale")
    torch.save(sd, tmp_path / "ck.bin")
    with pytest.raises(StateDictMismatchError, match="logit_scale"):
        _tiny(str(tmp_path / "ck.bin"))


def test_our_bpe_tokenizer_matches_open_clip(open_clip: types.ModuleType) -> None:
    from vlm.backbones.tokenizer import OPEN_CLIP_SPECIALS, ClipBPETokenizer

    ours = ClipBPETokenizer(context_length=32, special_tokens=OPEN_CLIP_SPECIALS)
    ref = open_clip.tokenizer.SimpleTokenizer(context_length=32)
    texts = ["a robot arm closing a window", "The robot's gripper pushes the puck!!", "humanoid running 123 km/h",
             "café — naïve &amp; ÜBER_test", "pick-place it'll we've", "word " * 40, "",
             "a <|startoftext|>robot<|endoftext|> arm", "<start_of_text>a <END_OF_TEXT>"]
    np.testing.assert_array_equal(ours(texts), ref(texts).numpy())
    np.testing.assert_array_equal(ours(texts, context_length=77), open_clip.tokenize(texts).numpy())


def _frame(h: int = 480, w: int = 640) -> np.ndarray:
    """A rendered-looking uint8 frame: smooth gradients, a floor, a few solid shapes."""
    y, x = np.mgrid[0:h, 0:w].astype(np.float32)
    img = np.stack([x / w, y / h, 0.5 + 0.5 * np.sin(x / 37.0) * np.cos(y / 23.0)], -1) * 200 + 20
    img[int(h * 0.7):, :] = (90, 110, 130)
    img[100:220, 150:300] = (230, 40, 40)
    img[260:300, 400:600] = (30, 200, 60)
    return np.clip(img, 0, 255).astype(np.uint8)


def _open_clip_eval_transform(img: np.ndarray, size: int, resize_mode: str) -> torch.Tensor:
    """open_clip's eval ``image_transform`` on a PIL image, step by step (what torchvision does with PIL images)."""
    from PIL import Image

    im = Image.fromarray(img)
    w, h = im.size
    if resize_mode == "squash":
        im = im.resize((size, size), Image.BICUBIC)
    elif resize_mode == "shortest":  # torchvision Resize(int): long side int(size * long / short); CenterCrop
        long = int(size * max(h, w) / min(h, w))
        nh, nw = (size, long) if h <= w else (long, size)
        im = im.resize((nw, nh), Image.BICUBIC)
        top, left = int(round((nh - size) / 2.0)), int(round((nw - size) / 2.0))
        im = im.crop((left, top, left + size, top + size))
    else:  # longest: ResizeKeepRatio(longest=1) then CenterCropOrPad with fill 0
        ratio = max(h / size, w / size)
        nh, nw = max(1, round(h / ratio)), max(1, round(w / ratio))
        canvas = Image.new("RGB", (size, size))
        canvas.paste(im.resize((nw, nh), Image.BICUBIC), ((size - nw) // 2, (size - nh) // 2))
        im = canvas
    x = torch.from_numpy(np.asarray(im, np.float32) / 255.0).permute(2, 0, 1)[None]
    return (x - torch.tensor(OPENAI_CLIP_MEAN).view(1, 3, 1, 1)) / torch.tensor(OPENAI_CLIP_STD).view(1, 3, 1, 1)


def _cos(a: torch.Tensor, b: torch.Tensor) -> float:
    return float(F.cosine_similarity(a.flatten(), b.flatten(), dim=0))


@pytest.mark.parametrize("resize_mode", ["shortest", "squash", "longest"])
def test_each_resize_mode_preprocesses_a_480x640_frame_like_open_clip(resize_mode: str) -> None:
    img = _frame()
    ours = clip_preprocess(torch.from_numpy(img)[None], 224, resize_mode=resize_mode)
    ref = _open_clip_eval_transform(img, 224, resize_mode)
    assert ours.shape == ref.shape == (1, 3, 224, 224)
    assert _cos(ours, ref) >= 0.9999
    others = [m for m in ("shortest", "squash", "longest") if m != resize_mode]
    assert all(_cos(clip_preprocess(torch.from_numpy(img)[None], 224, resize_mode=m), ref) < 0.99 for m in others)


def test_shortest_side_resize_truncates_the_long_side_like_torchvision() -> None:
    img = torch.zeros((1, 101, 150, 3), dtype=torch.uint8)  # 32 * 150 / 101 = 47.52: torchvision keeps 47
    img[..., 75:, :] = 255  # right half white: the crop offset shows in the first white column
    x = clip_preprocess(img, 32)
    ref = _open_clip_eval_transform(img[0].numpy(), 32, "shortest")
    assert _cos(x, ref) >= 0.9999
    with pytest.raises(ValueError, match="CLIP resize_mode 'fit' unknown; valid: shortest, longest, squash"):
        clip_preprocess(img, 32, resize_mode="fit")


def test_a_squash_tag_is_honoured(open_clip: types.ModuleType, monkeypatch: pytest.MonkeyPatch) -> None:
    real = open_clip.get_pretrained_cfg
    squash = {"resize_mode": "squash", "mean": OPENAI_CLIP_MEAN, "std": OPENAI_CLIP_STD}  # as ViT-H-14/dfn5b's
    monkeypatch.setattr(open_clip, "get_pretrained_cfg", lambda m, tag: squash if tag == "squashed" else real(m, tag))
    bb = make_backbone(f"clip:{TINY_NAME}/squashed", random_weights=True)
    assert bb.resize_mode == "squash" and bb.info()["resize_mode"] == "squash"
    assert _tiny().resize_mode == "shortest"
    img = _frame(48, 64)
    got = bb.preprocess(torch.from_numpy(img)[None])
    assert _cos(got, _open_clip_eval_transform(img, 32, "squash")) >= 0.9999
