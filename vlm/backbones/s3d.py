"""S3D-G text-video model trained on HowTo100M with MIL-NCE (RoboCLIP's VLM), written for this project.

Architecture (``antoine77340/S3D_HowTo100M`` ``s3dg.py``, facts only; no code copied):
- Input [B, 3, T, H, W] in [0, 1] (T = 32 in training and RoboCLIP; RoboCLIP's MetaWorld code feeds
  0-255, ``pixels="raw"``); a 3-D space-to-depth step turns
  it into [B, 24, T/2, H/2, W/2]; ``conv1`` = Conv3d(24, 64, (2, 4, 4), padding (1, 2, 2)) whose
  output drops its first slice in T, H and W (TensorFlow 'SAME' emulation).
- Every conv is bias-free, followed by BatchNorm3d and ReLU (``STConv3D``: ``conv1``/``bn1`` and, if
  separable, a temporal ``conv2``/``bn2``); separable convs are (1, k, k) then (k, 1, 1).
- Max pools pad with zeros 'SAME'-style and round up; ``SelfGating`` multiplies channels by a sigmoid
  of a linear map of their space-time mean.
- Stages: maxpool_2a, conv_2b (64), conv_2c (192, separable), gating, maxpool_3a, mixed_3b/3c,
  maxpool_4a, mixed_4b..4f, maxpool_5a, mixed_5b/5c (inception blocks with gated branches), global
  mean, ``fc`` 1024 -> 512 (``video_embedding``).
- Text: lower-cased words (``[\\w']+``) mapped through the word dictionary ``s3d_dict.npy`` (id =
  index + 1, unknown words dropped, at most 16 kept, zero-padded; all zeros if none is known; a dictionary
  of any length is accepted and a kept word whose id falls off the table is refused by name);
  ``word_embd`` (66,250 x 300) -> ``fc1`` (2048) + ReLU -> max over the 16 positions -> ``fc2`` (512).
- Similarity in the original: the raw dot product of the two 512-d embeddings. This backbone returns
  L2-normalised embeddings (cosine) by default, like every backbone; ``normalize=False`` gives raw ones.
Checkpoint: ``s3d_howto100m.pth`` (``torch.load(weights_only=True)``), keys exactly these module names;
BatchNorm ``num_batches_tracked`` counters may be absent.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from vlm.backbones.base import TorchBackbone
from vlm.backbones.checkpoint import WeightsFileError, load_checked, read_state_dict
from vlm.backbones.preprocessing import S3D_PIXELS, s3d_preprocess

# (out_0a, out_1a, out_1b, out_2a, out_2b, out_3b) of each inception block.
INCEPTION_BLOCKS: dict[str, tuple[int, int, int, int, int, int]] = {
    "mixed_3b": (64, 96, 128, 16, 32, 32),
    "mixed_3c": (128, 128, 192, 32, 96, 64),
    "mixed_4b": (192, 96, 208, 16, 48, 64),
    "mixed_4c": (160, 112, 224, 24, 64, 64),
    "mixed_4d": (128, 128, 256, 24, 64, 64),
    "mixed_4e": (112, 144, 288, 32, 64, 64),
    "mixed_4f": (256, 160, 320, 32, 128, 128),
    "mixed_5b": (256, 160, 320, 32, 128, 128),
    "mixed_5c": (384, 192, 384, 48, 128, 128),
}
OPTIONAL_KEYS = ("*num_batches_tracked",)
"""BatchNorm counters: never read in eval mode, so a checkpoint may omit them."""


@dataclass(frozen=True)
class S3DConfig:
    """Sizes of the S3D text-video model; the default is the HowTo100M one. ``width`` scales every conv."""

    width: float = 1.0
    embed_dim: int = 512
    num_embeddings: int = 66250
    word_embedding_dim: int = 300
    text_hidden: int = 2048
    max_words: int = 16
    space_to_depth: bool = True

    def ch(self, c: int) -> int:
        return max(1, int(round(c * self.width)))


class STConv3D(nn.Module):
    """Bias-free Conv3d + BatchNorm + ReLU; separable: (1, k, k) then (k, 1, 1), each with BN + ReLU."""

    def __init__(self, cin: int, cout: int, kernel: tuple[int, int, int], stride: int | tuple[int, int, int] = 1,
                 padding: int | tuple[int, int, int] = 0, separable: bool = False) -> None:
        super().__init__()
        self.separable = separable
        k = tuple(kernel)
        if separable:
            s = (stride,) * 3 if isinstance(stride, int) else tuple(stride)
            p = (padding,) * 3 if isinstance(padding, int) else tuple(padding)
            self.conv1 = nn.Conv3d(cin, cout, (1, k[1], k[2]), (1, s[1], s[2]), (0, p[1], p[2]), bias=False)
            self.bn1 = nn.BatchNorm3d(cout)
            self.conv2 = nn.Conv3d(cout, cout, (k[0], 1, 1), (s[0], 1, 1), (p[0], 0, 0), bias=False)
            self.bn2 = nn.BatchNorm3d(cout)
        else:
            self.conv1 = nn.Conv3d(cin, cout, kernel, stride, padding, bias=False)
            self.bn1 = nn.BatchNorm3d(cout)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = F.relu(self.bn1(self.conv1(x)))
        return F.relu(self.bn2(self.conv2(x))) if self.separable else x


class SelfGating(nn.Module):
    """Scale each channel by sigmoid(fc(mean over T, H, W))."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.fc = nn.Linear(channels, channels)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x * torch.sigmoid(self.fc(x.mean(dim=(2, 3, 4))))[:, :, None, None, None]


class MaxPoolSame(nn.Module):
    """Max pool with TensorFlow 'SAME' zero padding (max(k - s, 0) split low/high) and ceil rounding."""

    def __init__(self, kernel: tuple[int, int, int], stride: tuple[int, int, int]) -> None:
        super().__init__()
        pads = [(max(k - s, 0) // 2, max(k - s, 0) - max(k - s, 0) // 2) for k, s in zip(kernel, stride, strict=True)]
        (t0, t1), (h0, h1), (w0, w1) = pads
        self.padding = (w0, w1, h0, h1, t0, t1)
        self.pool = nn.MaxPool3d(kernel, stride, ceil_mode=True)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.pool(F.pad(x, self.padding, value=0.0))


class InceptionBlock(nn.Module):
    """Four gated branches: 1x1x1; 1x1x1 -> sep 3x3x3; 1x1x1 -> sep 3x3x3; maxpool 3x3x3 -> 1x1x1."""

    def __init__(self, cin: int, o0a: int, o1a: int, o1b: int, o2a: int, o2b: int, o3b: int) -> None:
        super().__init__()
        self.conv_b0 = STConv3D(cin, o0a, (1, 1, 1))
        self.conv_b1_a = STConv3D(cin, o1a, (1, 1, 1))
        self.conv_b1_b = STConv3D(o1a, o1b, (3, 3, 3), padding=1, separable=True)
        self.conv_b2_a = STConv3D(cin, o2a, (1, 1, 1))
        self.conv_b2_b = STConv3D(o2a, o2b, (3, 3, 3), padding=1, separable=True)
        self.maxpool_b3 = nn.MaxPool3d((3, 3, 3), stride=1, padding=1)
        self.conv_b3_b = STConv3D(cin, o3b, (1, 1, 1))
        self.gating_b0, self.gating_b1 = SelfGating(o0a), SelfGating(o1b)
        self.gating_b2, self.gating_b3 = SelfGating(o2b), SelfGating(o3b)
        self.output_dim = o0a + o1b + o2b + o3b

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b0 = self.gating_b0(self.conv_b0(x))
        b1 = self.gating_b1(self.conv_b1_b(self.conv_b1_a(x)))
        b2 = self.gating_b2(self.conv_b2_b(self.conv_b2_a(x)))
        b3 = self.gating_b3(self.conv_b3_b(self.maxpool_b3(x)))
        return torch.cat((b0, b1, b2, b3), dim=1)


class SentenceEmbedding(nn.Module):
    """Word ids [N, max_words] -> [N, D]: embedding, fc1 + ReLU, max over words, fc2."""

    def __init__(self, cfg: S3DConfig) -> None:
        super().__init__()
        self.word_embd = nn.Embedding(cfg.num_embeddings, cfg.word_embedding_dim)
        self.fc1 = nn.Linear(cfg.word_embedding_dim, cfg.text_hidden)
        self.fc2 = nn.Linear(cfg.text_hidden, cfg.embed_dim)

    def forward(self, ids: torch.Tensor) -> torch.Tensor:
        x = F.relu(self.fc1(self.word_embd(ids)))
        return self.fc2(x.max(dim=1).values)


class S3D(nn.Module):
    """The S3D-G video tower and the word-dictionary text module (``text_module``)."""

    mixed_3b: InceptionBlock  # the blocks called by name below (added from INCEPTION_BLOCKS)
    mixed_3c: InceptionBlock
    mixed_5b: InceptionBlock
    mixed_5c: InceptionBlock

    def __init__(self, cfg: S3DConfig = S3DConfig()) -> None:
        super().__init__()
        self.config = cfg
        c = cfg.ch
        if cfg.space_to_depth:
            self.conv1 = STConv3D(24, c(64), (2, 4, 4), stride=1, padding=(1, 2, 2))
        else:
            self.conv1 = STConv3D(3, c(64), (3, 7, 7), stride=2, padding=(1, 3, 3))
        self.maxpool_2a = MaxPoolSame((1, 3, 3), (1, 2, 2))
        self.conv_2b = STConv3D(c(64), c(64), (1, 1, 1))
        self.conv_2c = STConv3D(c(64), c(192), (3, 3, 3), padding=1, separable=True)
        self.gating = SelfGating(c(192))
        self.maxpool_3a = MaxPoolSame((1, 3, 3), (1, 2, 2))
        self.maxpool_4a = MaxPoolSame((3, 3, 3), (2, 2, 2))
        self.maxpool_5a = MaxPoolSame((2, 2, 2), (2, 2, 2))
        cin = c(192)
        for name, outs in INCEPTION_BLOCKS.items():
            block = InceptionBlock(cin, *(c(o) for o in outs))
            self.add_module(name, block)
            cin = block.output_dim
        self.fc = nn.Linear(cin, cfg.embed_dim)
        self.text_module = SentenceEmbedding(cfg)

    @staticmethod
    def space_to_depth(x: torch.Tensor) -> torch.Tensor:
        """[B, C, T, H, W] -> [B, 8C, T/2, H/2, W/2], the 2x2x2 neighbourhood moved into channels."""
        b, ch, t, h, w = x.shape
        if t % 2 or h % 2 or w % 2:
            raise ValueError(f"S3D space-to-depth needs even T, H, W; got {t}x{h}x{w}")
        x = x.view(b, ch, t // 2, 2, h // 2, 2, w // 2, 2).permute(0, 3, 5, 7, 1, 2, 4, 6)
        return x.reshape(b, 8 * ch, t // 2, h // 2, w // 2)

    def encode_video(self, x: torch.Tensor) -> torch.Tensor:
        """Video [B, 3, T, H, W] in [0, 1] -> ``video_embedding`` [B, D]."""
        if self.config.space_to_depth:
            x = self.conv1(self.space_to_depth(x))[:, :, 1:, 1:, 1:]
        else:
            x = self.conv1(x)
        x = self.gating(self.conv_2c(self.conv_2b(self.maxpool_2a(x))))
        x = self.mixed_3c(self.mixed_3b(self.maxpool_3a(x)))
        x = self.maxpool_4a(x)
        for name in ("mixed_4b", "mixed_4c", "mixed_4d", "mixed_4e", "mixed_4f"):
            x = getattr(self, name)(x)
        x = self.mixed_5c(self.mixed_5b(self.maxpool_5a(x)))
        return self.fc(x.mean(dim=(2, 3, 4)))

    def encode_text(self, ids: torch.Tensor) -> torch.Tensor:
        """Word ids [N, max_words] -> ``text_embedding`` [N, D]."""
        return self.text_module(ids)


class S3DWordTokenizer:
    """Sentence -> word ids through the HowTo100M word dictionary (id = index + 1; 0 pads)."""

    def __init__(self, words: Sequence[str], max_words: int = 16, num_embeddings: int | None = None) -> None:
        self.word_to_id = {str(w): i + 1 for i, w in enumerate(words)}
        self.max_words = max_words
        self.num_embeddings = num_embeddings
        """Rows of the word-embedding table; a prompt word whose id falls off it is refused (None: unchecked)."""

    @classmethod
    def from_file(cls, path: str | Path, max_words: int = 16, num_embeddings: int | None = None) -> S3DWordTokenizer:
        """Read ``s3d_dict.npy`` (an array of strings; loaded without pickle)."""
        try:
            words = np.load(str(path), allow_pickle=False)
        except ValueError as e:
            why = ("it holds pickled objects; the dictionary must be a plain string array (no pickled objects)"
                   if "pickle" in str(e) else f"not a .npy array ({e})")
            raise WeightsFileError(str(path), why, "s3d-howto100m", kind="word dictionary") from None
        except (OSError, EOFError) as e:
            raise WeightsFileError(str(path), f"cannot be read ({e})", "s3d-howto100m",
                                   kind="word dictionary") from None
        if words.ndim != 1 or words.dtype.kind not in "US":
            raise WeightsFileError(str(path), f"expected a 1-d array of words, got {words.dtype} {words.shape}",
                                   "s3d-howto100m", kind="word dictionary")
        return cls([str(w) for w in words.tolist()], max_words, num_embeddings)

    def __len__(self) -> int:
        return len(self.word_to_id)

    def words(self, sentence: str) -> list[str]:
        return re.findall(r"[\w']+", sentence.lower())

    def tokenize(self, sentences: str | Sequence[str]) -> np.ndarray:
        """int64[N, max_words]: known words' ids in order, truncated, zero-padded."""
        if isinstance(sentences, str):
            sentences = [sentences]
        out = np.zeros((len(sentences), self.max_words), dtype=np.int64)
        for row, s in enumerate(sentences):
            words = [w for w in self.words(s) if w in self.word_to_id][: self.max_words]
            ids = [self.word_to_id[w] for w in words]
            if self.num_embeddings is not None:
                # the official code accepts any dictionary and fails only on a lookup past the table
                for w, i in zip(words, ids, strict=True):
                    if i >= self.num_embeddings:
                        raise ValueError(
                            f"prompt {s!r}: the word {w!r} has dictionary id {i}, past the word-embedding table's "
                            f"{self.num_embeddings} rows (ids 0..{self.num_embeddings - 1}); the dictionary is "
                            f"longer than the checkpoint's table, so rephrase the prompt without it")
            out[row, : len(ids)] = ids
        return out


def build_s3d(cfg: S3DConfig = S3DConfig(), device: str | torch.device | None = None) -> S3D:
    """An S3D with random weights; ``device="meta"`` builds the structure without allocating it."""
    if device is None:
        return S3D(cfg)
    with torch.device(device):
        return S3D(cfg)


def load_s3d_weights(model: S3D, path: str | Path) -> None:
    """Load ``s3d_howto100m.pth`` strictly (BatchNorm counters optional)."""
    load_checked(model, read_state_dict(path, "s3d-howto100m"), str(path), optional=OPTIONAL_KEYS,
                 name="s3d-howto100m")


class S3DBackbone(TorchBackbone):
    """S3D HowTo100M as a VideoTextBackbone: 32-frame clips in [0, 1]; prompts through the word dictionary."""

    model: S3D

    def __init__(self, model: S3D, tokenizer: S3DWordTokenizer, *, device: str | torch.device = "cpu",
                 batch_size: int = 32, frames_per_clip: int = 32, image_size: int = 224, normalize: bool = True,
                 pixels: str = "unit", description: str = "", weights_path: Path | None = None) -> None:
        super().__init__(model, device=device, batch_size=batch_size)
        self.name, self.description, self.weights_path = "s3d-howto100m", description, weights_path
        self.frames_per_clip, self.image_size = frames_per_clip, image_size
        self.embed_dim = model.config.embed_dim
        self.tokenizer, self.normalize = tokenizer, normalize
        if pixels not in S3D_PIXELS:
            raise ValueError(f"S3D pixels {pixels!r} unknown; valid: {', '.join(S3D_PIXELS)}")
        self.pixels = pixels

    def _video_batch(self, frames: torch.Tensor) -> torch.Tensor:
        return self.model.encode_video(s3d_preprocess(frames, self.image_size, self.pixels))

    def _text_batch(self, texts: list[str]) -> torch.Tensor:
        return self.model.encode_text(torch.from_numpy(self.tokenizer.tokenize(texts)).to(self.device))

    def encode_video(self, frames: np.ndarray) -> np.ndarray:
        return super().encode_video(frames) if self.normalize else self._raw(frames, video=True)

    def encode_text(self, texts: Sequence[str]) -> np.ndarray:
        return super().encode_text(texts) if self.normalize else self._raw(list(texts), video=False)

    def similarity(self, video_emb: np.ndarray, text_emb: np.ndarray) -> np.ndarray:
        if self.normalize:
            return super().similarity(video_emb, text_emb)
        return np.sum(np.atleast_2d(video_emb) * np.atleast_2d(text_emb), axis=-1).astype(np.float32)

    def _raw(self, data: np.ndarray | list[str], video: bool) -> np.ndarray:
        if video:
            self._check_frames(data)  # type: ignore[arg-type]
        out = []
        with torch.inference_mode(), self._autocast():
            for i in range(0, len(data), self.batch_size):
                chunk = data[i : i + self.batch_size]
                y = (self._video_batch(torch.from_numpy(np.ascontiguousarray(chunk)).to(self.device)) if video
                     else self._text_batch(list(chunk)))
                out.append(y.float().cpu())
        return torch.cat(out).numpy() if out else np.zeros((0, self.embed_dim), np.float32)

    def info(self) -> dict:
        return {**super().info(), "normalize": self.normalize, "pixels": self.pixels,
                "weights": str(self.weights_path) if self.weights_path else "random"}


def make_s3d(*, device: str = "cpu", batch_size: int = 32, weights: str | None = None, task: object = None,
             dictionary: str | None = None, config: S3DConfig | None = None, random_weights: bool = False,
             frames_per_clip: int = 32, image_size: int = 224, normalize: bool = True, pixels: str = "unit",
             words: Sequence[str] | None = None, download: bool = False) -> S3DBackbone:
    """Build ``s3d-howto100m``: weights and word dictionary resolved like every weight file.

    ``words`` (a word list) replaces the dictionary file and ``config`` the sizes, for tests;
    ``random_weights=True`` keeps random weights (benchmarks only).
    """
    from vlm.backbones.weights import resolve_backbone_weights

    cfg = config or S3DConfig()
    path = None if random_weights else resolve_backbone_weights("s3d-howto100m", weights, download)
    if words is not None:
        tokenizer = S3DWordTokenizer(words, cfg.max_words, cfg.num_embeddings)
    else:
        dict_path = resolve_backbone_weights("s3d-howto100m-dict", dictionary, download)
        tokenizer = S3DWordTokenizer.from_file(dict_path, cfg.max_words, cfg.num_embeddings)
    state = read_state_dict(path, "s3d-howto100m") if path is not None else None  # fails before the build
    model = build_s3d(cfg)
    if state is not None:
        load_checked(model, state, str(path), optional=OPTIONAL_KEYS, name="s3d-howto100m")
    desc = f"S3D-G HowTo100M (MIL-NCE), {frames_per_clip} frames, {cfg.embed_dim}-d" + (
        " [RANDOM WEIGHTS]" if path is None else "")
    return S3DBackbone(model, tokenizer, device=device, batch_size=batch_size, frames_per_clip=frames_per_clip,
                       image_size=image_size, normalize=normalize, pixels=pixels, description=desc, weights_path=path)
