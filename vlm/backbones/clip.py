"""CLIP image-text models through open_clip (``clip:<model>/<pretrained tag>``), pooled over a clip's frames.

open_clip builds the model (``create_model(name, pretrained=None)``) and tokenizer; the weights are
resolved by the harness (explicit path, env var, cache) and loaded by it strictly (safetensors or
``torch.load(weights_only=True)``), so open_clip never downloads at training time. Images are
preprocessed here in torch with open_clip's eval transform re-implemented for the tag's ``resize_mode``
(shortest: bicubic resize of the shorter side and centre crop; squash; longest), mean/std and
interpolation, because open_clip's transforms need torchvision. ``import open_clip`` itself imports
torchvision, so these backbones need a torchvision build matching the installed torch (``pip install
open-clip-torch torchvision``); the ViCLIP, S3D and synthetic backbones do not.

Video: ``frames_per_clip`` = 1 by default (one image per segment, VLM-RM style); given T frames, a
clip's embedding is the mean of its T normalised frame embeddings, re-normalised (``pooling="mean"``),
so it can stand in for a video model (the MVR-CLIP ablation).
"""

from __future__ import annotations

import inspect
from pathlib import Path
from typing import Any

import numpy as np
import torch

from vlm.backbones.base import TorchBackbone
from vlm.backbones.checkpoint import load_checked, read_state_dict
from vlm.backbones.openclip import import_open_clip
from vlm.backbones.preprocessing import (
    CLIP_RESIZE_MODES,
    OPENAI_CLIP_MEAN,
    OPENAI_CLIP_STD,
    check_video_batch,
    clip_preprocess,
)

DEFAULT_CLIP = "clip:ViT-H-14/laion2b_s32b_b79k"
POOLINGS = ("mean",)


def _pretrained_preprocess(open_clip: Any, model_name: str, tag: str, model: torch.nn.Module) -> dict[str, Any]:
    cfg: dict[str, Any] = dict(getattr(model.visual, "preprocess_cfg", {}) or {})
    try:
        cfg.update({k: v for k, v in (open_clip.get_pretrained_cfg(model_name, tag) or {}).items()
                    if k in ("mean", "std", "interpolation", "resize_mode")})
    except Exception:  # an unknown tag (e.g. a local fine-tune) keeps the model config's defaults
        pass
    return cfg


class ClipBackbone(TorchBackbone):
    """An open_clip model as a VideoTextBackbone: per-frame image embeddings, mean-pooled per clip."""

    model: Any
    """The open_clip model (untyped: ``encode_image``, ``encode_text``)."""

    def __init__(self, name: str, model: torch.nn.Module, tokenizer: Any, *, image_size: int,
                 mean: tuple[float, ...] = OPENAI_CLIP_MEAN, std: tuple[float, ...] = OPENAI_CLIP_STD,
                 interpolation: str = "bicubic", resize_mode: str = "shortest", embed_dim: int,
                 frames_per_clip: int = 1, pooling: str = "mean",
                 device: str | torch.device = "cpu", batch_size: int = 32, description: str = "",
                 weights_path: Path | None = None) -> None:
        if pooling not in POOLINGS:
            raise ValueError(f"pooling {pooling!r} unknown; valid: {', '.join(POOLINGS)}")
        super().__init__(model, device=device, batch_size=batch_size)
        self.name, self.description, self.weights_path = name, description, weights_path
        self.tokenizer, self.pooling = tokenizer, pooling
        self.image_size, self.embed_dim, self.frames_per_clip = image_size, embed_dim, frames_per_clip
        if resize_mode not in CLIP_RESIZE_MODES:
            raise ValueError(f"CLIP resize_mode {resize_mode!r} unknown; valid: {', '.join(CLIP_RESIZE_MODES)}")
        self.mean, self.std, self.interpolation, self.resize_mode = tuple(mean), tuple(std), interpolation, resize_mode

    def _check_frames(self, frames: np.ndarray) -> None:
        check_video_batch(frames)  # any number of frames: they are pooled

    def preprocess(self, images: torch.Tensor) -> torch.Tensor:
        """uint8[N, H, W, 3] -> the model's normalised input [N, 3, S, S]."""
        return clip_preprocess(images, self.image_size, self.mean, self.std, self.interpolation, self.resize_mode)

    def _video_batch(self, frames: torch.Tensor) -> torch.Tensor:
        b, t = frames.shape[:2]
        emb = self.model.encode_image(self.preprocess(frames.reshape(b * t, *frames.shape[2:])))
        return torch.nn.functional.normalize(emb.float(), dim=-1).view(b, t, -1).mean(dim=1)

    def _text_batch(self, texts: list[str]) -> torch.Tensor:
        return self.model.encode_text(self.tokenizer(texts).to(self.device))

    def info(self) -> dict:
        return {**super().info(), "resize_mode": self.resize_mode,
                "weights": str(self.weights_path) if self.weights_path else "random"}


def make_clip(name: str = DEFAULT_CLIP, *, device: str = "cpu", batch_size: int = 32, weights: str | None = None,
              task: object = None, random_weights: bool = False, frames_per_clip: int = 1,
              pooling: str = "mean", download: bool = False) -> ClipBackbone:
    """Build ``clip:<model>/<tag>`` with the resolved weights (``random_weights=True``: benchmarks/tests only)."""
    from vlm.backbones.weights import parse_clip_name, resolve_backbone_weights

    model_name, tag = parse_clip_name(name)
    path = None if random_weights else resolve_backbone_weights(name, weights, download)
    state = read_state_dict(path, name) if path is not None else None  # a bad file fails before the build
    open_clip = import_open_clip()
    kwargs: dict[str, Any] = {"pretrained": None}
    if "pretrained_text" in inspect.signature(open_clip.create_model).parameters:
        kwargs["pretrained_text"] = False  # no base-tower downloads: the full checkpoint is loaded below
    model = open_clip.create_model(model_name, **kwargs)
    if state is not None:
        load_checked(model, state, str(path), name=name)
    pre = _pretrained_preprocess(open_clip, model_name, tag, model)
    size = pre.get("size", getattr(model.visual, "image_size", 224))
    size = int(size[0] if isinstance(size, list | tuple) else size)
    embed_dim = int(open_clip.get_model_config(model_name)["embed_dim"])
    desc = f"open_clip {model_name} ({tag}), per-frame, {pooling}-pooled, {embed_dim}-d" + (
        " [RANDOM WEIGHTS]" if path is None else "")
    return ClipBackbone(name, model, open_clip.get_tokenizer(model_name), image_size=size,
                        mean=tuple(pre.get("mean", OPENAI_CLIP_MEAN)), std=tuple(pre.get("std", OPENAI_CLIP_STD)),
                        interpolation=str(pre.get("interpolation", "bicubic")),
                        resize_mode=str(pre.get("resize_mode") or "shortest"), embed_dim=embed_dim,
                        frames_per_clip=frames_per_clip, pooling=pooling, device=device, batch_size=batch_size,
                        description=desc, weights_path=path)
