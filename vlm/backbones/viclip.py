"""ViCLIP (InternVid), written for this project from its published architecture, with both checkpoint layouts.

Architecture (InternVideo ``Data/InternVid/viclip``, facts only; no code copied):
- Vision: ``Conv3d(3, W, (1, p, p))`` patches every frame; a class token; a spatial positional
  embedding [(S/p)^2 + 1, W] added to every frame's tokens; a temporal positional embedding [1, 8, W]
  added to every patch token (not the class token); the patch tokens of all 8 frames joined into one
  sequence behind one class token (joint space-time attention); ``ln_pre``; pre-LN transformer blocks
  (``nn.MultiheadAttention``-style packed q/k/v, QuickGELU MLP ``c_fc``/``c_proj``); ``ln_post`` of the
  class token times ``proj`` [W, D]. Inference never masks tokens (the training code drops 90%).
- Text: the CLIP text transformer with a causal mask, context 32, vocabulary 49,408, pooled at the
  end-of-text token (the largest id) after ``ln_final``, times ``text_projection`` [W, D].
- ViCLIP-L/14: vision 1024 wide, 24 layers, 16 heads, D = 768; text 768 wide, 12 layers, 12 heads.
  ViCLIP-B/16: vision 768 wide, 12 layers, 12 heads, D = 512; text 512 wide, 12 layers, 8 heads.

Module and parameter names reproduce the official state-dict keys (``vision_encoder.conv1.weight``,
``vision_encoder.transformer.resblocks.N.attn.in_proj_weight``, ``text_encoder.token_embedding.weight``,
``temp``, ...), so both official files load strictly:
- InternVideo ``ViClip-InternVid-10M-FLT.pth``: ``torch.load(p, weights_only=True)["model"]``;
- ``OpenGVLab/ViCLIP-{L-14,B-16}-hf`` ``model.safetensors``: the same keys as a flat dict (the -hf
  model class keeps the submodule names; checked here against files this project writes, not against
  the downloaded file: there is no hub access where it was written). A wrapper prefix (``module.``,
  ``model.``) is stripped; any other difference fails naming the keys.
Frames: 8 per clip, resized to 224, /255, ImageNet mean/std. Embeddings are compared by cosine.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from vlm.backbones.base import TorchBackbone
from vlm.backbones.checkpoint import load_checked, read_state_dict
from vlm.backbones.preprocessing import viclip_preprocess
from vlm.backbones.tokenizer import ClipBPETokenizer


@dataclass(frozen=True)
class ViCLIPConfig:
    """Sizes of a ViCLIP model; `VICLIP_L` and `VICLIP_B` are the official ones."""

    image_size: int = 224
    patch_size: int = 14
    num_frames: int = 8
    vision_width: int = 1024
    vision_layers: int = 24
    vision_heads: int = 16
    embed_dim: int = 768
    text_width: int = 768
    text_layers: int = 12
    text_heads: int = 12
    vocab_size: int = 49408
    context_length: int = 32

    @property
    def grid(self) -> int:
        return self.image_size // self.patch_size

    def __post_init__(self) -> None:
        if self.image_size % self.patch_size:
            raise ValueError(f"image_size {self.image_size} is not a multiple of patch_size {self.patch_size}")
        towers = ((self.vision_width, self.vision_heads, "vision"), (self.text_width, self.text_heads, "text"))
        for w, h, what in towers:
            if w % h:
                raise ValueError(f"{what} width {w} is not divisible by its {h} heads")


VICLIP_L = ViCLIPConfig()
VICLIP_B = ViCLIPConfig(patch_size=16, vision_width=768, vision_layers=12, vision_heads=12, embed_dim=512,
                        text_width=512, text_heads=8)
VICLIP_CONFIGS = {"l": VICLIP_L, "b": VICLIP_B}


class QuickGELU(nn.Module):
    """x * sigmoid(1.702 x), the activation ViCLIP (like OpenAI CLIP) was trained with."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x * torch.sigmoid(1.702 * x)


class SelfAttention(nn.Module):
    """Multi-head self-attention with ``nn.MultiheadAttention``'s parameter names (packed q/k/v in, out_proj).

    Batch-first, computed with ``scaled_dot_product_attention`` (memory-efficient kernels on CPU and GPU).
    """

    def __init__(self, width: int, heads: int) -> None:
        super().__init__()
        self.heads = heads
        self.in_proj_weight = nn.Parameter(torch.empty(3 * width, width))
        self.in_proj_bias = nn.Parameter(torch.zeros(3 * width))
        self.out_proj = nn.Linear(width, width)
        nn.init.xavier_uniform_(self.in_proj_weight)
        nn.init.zeros_(self.out_proj.bias)

    def forward(self, x: torch.Tensor, causal: bool = False) -> torch.Tensor:
        b, n, w = x.shape
        qkv = F.linear(x, self.in_proj_weight, self.in_proj_bias).view(b, n, 3, self.heads, w // self.heads)
        q, k, v = qkv.unbind(2)
        out = F.scaled_dot_product_attention(q.transpose(1, 2), k.transpose(1, 2), v.transpose(1, 2), is_causal=causal)
        return self.out_proj(out.transpose(1, 2).reshape(b, n, w))


class ResidualBlock(nn.Module):
    """Pre-LN transformer block: x + attn(ln_1(x)), then x + mlp(ln_2(x)) with a 4x QuickGELU MLP."""

    def __init__(self, width: int, heads: int) -> None:
        super().__init__()
        self.attn = SelfAttention(width, heads)
        self.ln_1 = nn.LayerNorm(width)
        self.mlp = nn.Sequential(OrderedDict([
            ("c_fc", nn.Linear(width, 4 * width)), ("gelu", QuickGELU()), ("c_proj", nn.Linear(4 * width, width)),
        ]))
        self.ln_2 = nn.LayerNorm(width)

    def forward(self, x: torch.Tensor, causal: bool = False) -> torch.Tensor:
        x = x + self.attn(self.ln_1(x), causal=causal)
        return x + self.mlp(self.ln_2(x))


class Transformer(nn.Module):
    """A stack of `ResidualBlock` (keys ``resblocks.N.*``)."""

    def __init__(self, width: int, layers: int, heads: int) -> None:
        super().__init__()
        self.resblocks = nn.ModuleList(ResidualBlock(width, heads) for _ in range(layers))

    def forward(self, x: torch.Tensor, causal: bool = False) -> torch.Tensor:
        for block in self.resblocks:
            x = block(x, causal=causal)
        return x


class ViCLIPVision(nn.Module):
    """Joint space-time ViT over a clip: [B, 3, T, S, S] -> [B, D] (class token, projected)."""

    def __init__(self, cfg: ViCLIPConfig) -> None:
        super().__init__()
        w, p = cfg.vision_width, cfg.patch_size
        self.num_frames = cfg.num_frames
        self.conv1 = nn.Conv3d(3, w, (1, p, p), (1, p, p), bias=False)
        scale = w**-0.5
        self.class_embedding = nn.Parameter(scale * torch.randn(w))
        self.positional_embedding = nn.Parameter(scale * torch.randn(cfg.grid**2 + 1, w))
        self.ln_pre = nn.LayerNorm(w)
        # The reference initialises this to zeros; small noise keeps frame order visible in random-weight tests.
        self.temporal_positional_embedding = nn.Parameter(0.02 * torch.randn(1, cfg.num_frames, w))
        self.transformer = Transformer(w, cfg.vision_layers, cfg.vision_heads)
        self.ln_post = nn.LayerNorm(w)
        self.proj = nn.Parameter(scale * torch.randn(w, cfg.embed_dim))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.conv1(x)  # [B, W, T, g, g]
        b, w, t = x.shape[:3]
        if t != 1 and t != self.num_frames:
            raise ValueError(f"ViCLIP takes {self.num_frames} frames (or 1 image), got {t}")
        x = x.flatten(3).permute(0, 3, 2, 1)  # [B, N, T, W]: patch-major, time-minor token order
        x = x + self.positional_embedding[1:].to(x.dtype)[None, :, None, :]
        temporal: torch.Tensor = self.temporal_positional_embedding
        if t == 1:  # a single image: the mean temporal embedding (as the reference does)
            temporal = temporal.mean(1, keepdim=True)
        x = (x + temporal.to(x.dtype)[:, None, :, :]).reshape(b, -1, w)
        cls = (self.class_embedding + self.positional_embedding[0]).to(x.dtype).expand(b, 1, w)
        x = self.transformer(self.ln_pre(torch.cat([cls, x], dim=1)))
        return self.ln_post(x[:, 0]) @ self.proj.to(x.dtype)


class ViCLIPText(nn.Module):
    """CLIP text transformer: token ids [N, ctx] -> [N, D], pooled at the end-of-text (largest) id."""

    def __init__(self, cfg: ViCLIPConfig) -> None:
        super().__init__()
        w = cfg.text_width
        self.context_length = cfg.context_length
        self.token_embedding = nn.Embedding(cfg.vocab_size, w)
        nn.init.normal_(self.token_embedding.weight, std=0.02)
        self.positional_embedding = nn.Parameter(0.01 * torch.randn(cfg.context_length, w))
        self.transformer = Transformer(w, cfg.text_layers, cfg.text_heads)
        self.ln_final = nn.LayerNorm(w)
        self.text_projection = nn.Parameter(w**-0.5 * torch.randn(w, cfg.embed_dim))

    def forward(self, tokens: torch.Tensor) -> torch.Tensor:
        x = self.token_embedding(tokens) + self.positional_embedding[: tokens.shape[1]]
        x = self.ln_final(self.transformer(x, causal=True))
        pooled = x[torch.arange(x.shape[0], device=x.device), tokens.argmax(dim=-1)]
        return pooled @ self.text_projection.to(pooled.dtype)


class ViCLIP(nn.Module):
    """The two towers plus the contrastive temperature ``temp`` (kept for the official key set)."""

    def __init__(self, cfg: ViCLIPConfig = VICLIP_L) -> None:
        super().__init__()
        self.config = cfg
        self.vision_encoder = ViCLIPVision(cfg)
        self.text_encoder = ViCLIPText(cfg)
        self.temp = nn.Parameter(torch.tensor(1 / 100.0))

    def encode_video(self, x: torch.Tensor) -> torch.Tensor:
        """Normalised video [B, 3, T, S, S] -> unnormalised embeddings [B, D]."""
        return self.vision_encoder(x)

    def encode_text(self, tokens: torch.Tensor) -> torch.Tensor:
        """Token ids [N, ctx] -> unnormalised embeddings [N, D]."""
        return self.text_encoder(tokens)


def build_viclip(cfg: ViCLIPConfig = VICLIP_L, device: str | torch.device | None = None) -> ViCLIP:
    """A ViCLIP with random weights; ``device="meta"`` builds the structure without allocating it."""
    if device is None:
        return ViCLIP(cfg)
    with torch.device(device):
        return ViCLIP(cfg)


def load_viclip_weights(model: ViCLIP, path: str | Path, name: str | None = None) -> None:
    """Load an official checkpoint (InternVideo ``.pth`` with a ``model`` key, or the -hf safetensors) strictly."""
    load_checked(model, read_state_dict(path, name), str(path), name=name)


class ViCLIPBackbone(TorchBackbone):
    """ViCLIP as a VideoTextBackbone: 8-frame clips and prompts -> normalised embeddings."""

    model: ViCLIP
    frames_per_clip = 8

    def __init__(self, name: str, model: ViCLIP, tokenizer: ClipBPETokenizer, *, device: str | torch.device = "cpu",
                 batch_size: int = 32, description: str = "", weights_path: Path | None = None) -> None:
        super().__init__(model, device=device, batch_size=batch_size)
        cfg = model.config
        self.name, self.description, self.weights_path = name, description, weights_path
        self.frames_per_clip, self.image_size, self.embed_dim = cfg.num_frames, cfg.image_size, cfg.embed_dim
        self.tokenizer = tokenizer
        self.context_length = cfg.context_length

    def _video_batch(self, frames: torch.Tensor) -> torch.Tensor:
        return self.model.encode_video(viclip_preprocess(frames, self.image_size))

    def _text_batch(self, texts: list[str]) -> torch.Tensor:
        tokens = torch.from_numpy(self.tokenizer.tokenize(texts, self.context_length)).to(self.device)
        return self.model.encode_text(tokens)

    def info(self) -> dict:
        return {**super().info(), "weights": str(self.weights_path) if self.weights_path else "random"}


def make_viclip(variant: str, *, device: str = "cpu", batch_size: int = 32, weights: str | None = None,
                task: object = None, config: ViCLIPConfig | None = None, random_weights: bool = False,
                vocab_path: str | None = None, download: bool = False, **overrides: int) -> ViCLIPBackbone:
    """Build ``viclip-l`` / ``viclip-b``: resolve and load the official weights unless ``random_weights``.

    ``config`` (or keyword overrides of its fields) builds a reduced model of the same architecture,
    for tests; ``random_weights=True`` keeps the random initialisation (benchmarks only, never training).
    """
    from vlm.backbones.weights import resolve_backbone_weights

    cfg = config or VICLIP_CONFIGS[variant]
    if overrides:
        cfg = replace(cfg, **overrides)
    name = f"viclip-{variant}"
    path = None if random_weights else resolve_backbone_weights(name, weights, download)
    state = read_state_dict(path, name) if path is not None else None  # a bad file fails before the build
    model = build_viclip(cfg)
    if state is not None:
        load_checked(model, state, str(path), name=name)
    vocab = vocab_path
    if vocab is None:
        from vlm.backbones.tokenizer import find_bpe_vocab

        if find_bpe_vocab() is None:
            vocab = str(resolve_backbone_weights("clip-bpe-vocab", None, download))
    tokenizer = ClipBPETokenizer(vocab, context_length=cfg.context_length)
    size = "L/14" if variant == "l" else "B/16"
    desc = f"ViCLIP-{size} (InternVid-10M-FLT), {cfg.num_frames} frames, {cfg.embed_dim}-d" + (
        " [RANDOM WEIGHTS]" if path is None else "")
    return ViCLIPBackbone(name, model, tokenizer, device=device, batch_size=batch_size, description=desc,
                          weights_path=path)


def count_parameters(model: nn.Module) -> int:
    """Number of parameter elements (works on the meta device)."""
    return sum(p.numel() for p in model.parameters())


def random_clips(n: int, cfg: ViCLIPConfig = VICLIP_L, seed: int = 0) -> np.ndarray:
    """uint8[n, T, S, S, 3] noise clips sized for ``cfg`` (benchmarks and tests)."""
    return np.random.default_rng(seed).integers(0, 256, (n, cfg.num_frames, cfg.image_size, cfg.image_size, 3),
                                                dtype=np.uint8)


def viclip_state_dict_keys(cfg: ViCLIPConfig = VICLIP_L) -> Sequence[str]:
    """The official key names for a config (from a meta-device build)."""
    return list(build_viclip(cfg, device="meta").state_dict())
