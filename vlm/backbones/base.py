"""The VideoTextBackbone interface every reward method uses, and the shared torch batching machinery.

A backbone turns clips (uint8[B, T, H, W, 3], T = ``frames_per_clip``) and prompts into L2-normalised
float32 embeddings in one space; ``similarity`` is their cosine. Torch backbones run in inference mode,
encode in batches of ``batch_size``, use fp16 autocast on CUDA and cache prompt embeddings, so a
method's prompt is encoded once.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from contextlib import nullcontext
from typing import Any

import numpy as np
import torch

from core.devices import select_device
from vlm.backbones.preprocessing import check_video_batch


def l2_normalize(x: np.ndarray, axis: int = -1) -> np.ndarray:
    """Rows scaled to unit length (zero rows stay zero), as float32."""
    x = np.asarray(x, dtype=np.float32)
    n = np.linalg.norm(x, axis=axis, keepdims=True)
    return (x / np.maximum(n, 1e-12)).astype(np.float32)


def cosine_similarity(video_emb: np.ndarray, text_emb: np.ndarray) -> np.ndarray:
    """[B] cosine of each video row with the text row (``text_emb`` [D], [1, D] or [B, D])."""
    v = l2_normalize(np.atleast_2d(video_emb))
    t = l2_normalize(np.atleast_2d(text_emb))
    if t.shape[0] not in (1, v.shape[0]):
        raise ValueError(f"text embeddings {t.shape} do not pair with video embeddings {v.shape}")
    return np.sum(v * t, axis=-1).astype(np.float32)


class VideoTextBackbone(ABC):
    """A video-text model: clips and prompts -> normalised embeddings in one space; cosine scores."""

    name: str = ""
    """Registry name, e.g. ``viclip-l``."""
    description: str = ""
    """One line for ``harness list backbones``."""
    frames_per_clip: int = 8
    """Frames one clip holds (8 ViCLIP, 32 S3D, 1 for a per-frame image model)."""
    image_size: int = 224
    """Square frame size the model consumes; render at this size to skip resizing."""
    embed_dim: int = 0
    """Embedding width D."""
    scores_states: bool = False
    """True where it scores segments' states (`encode_states`) instead of frames and prompts: no prompt is encoded."""
    needs_frames: bool = True
    """False where nothing needs rendering (a backbone that scores states)."""
    pooling: str | None = None
    """How an image model pools a clip's frames (``"mean"``), None for video models."""

    def __init__(self) -> None:
        self._text_cache: dict[str, np.ndarray] = {}

    @property
    def display_name(self) -> str:
        """How the backbone is named wherever results show (the synthetic one says it is not a VLM)."""
        return self.name

    @abstractmethod
    def encode_video(self, frames: np.ndarray) -> np.ndarray:
        """uint8[B, T, H, W, 3] -> float32[B, D], rows L2-normalised."""

    @abstractmethod
    def encode_text(self, texts: Sequence[str]) -> np.ndarray:
        """N prompts -> float32[N, D], rows L2-normalised."""

    def encode_states(self, states: np.ndarray, views: str | Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
        """(embeddings float32[B, D], scores float32[B]) of segments' states[B, T, obs_dim] seen from ``views`` (one
        or B), for a backbone that `scores_states`; others score frames."""
        raise TypeError(f"{self.name or type(self).__name__} scores frames, not states: call score(frames, prompt)")

    def similarity(self, video_emb: np.ndarray, text_emb: np.ndarray) -> np.ndarray:
        """[B] cosine similarity of video embeddings with one text embedding (or one per row)."""
        return cosine_similarity(video_emb, text_emb)

    def prompt_embedding(self, prompt: str) -> np.ndarray:
        """float32[D] of one prompt, computed once and cached."""
        if prompt not in self._text_cache:
            self._text_cache[prompt] = self.encode_text([prompt])[0]
        return self._text_cache[prompt]

    def score(self, frames: np.ndarray, prompt: str) -> tuple[np.ndarray, np.ndarray]:
        """(embeddings [B, D], cosine scores [B]) of clips against a prompt."""
        emb = self.encode_video(frames)
        return emb, self.similarity(emb, self.prompt_embedding(prompt))

    def reseed(self, seed: int | Sequence[int]) -> None:  # noqa: B027  (deterministic models draw nothing)
        """Draw the backbone's random numbers (a noisy instrument's) from ``seed`` on; deterministic ones ignore it."""

    def state_dict(self) -> dict[str, Any]:
        """What shapes the backbone's future outputs beyond its weights (a generator's state), for checkpoints;
        empty for deterministic models."""
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:  # noqa: B027  (stateless by default)
        """Restore `state_dict`."""

    def info(self) -> dict[str, Any]:
        """What to record with a run: name, description and shape facts."""
        return {
            "name": self.name, "display_name": self.display_name, "description": self.description,
            "frames_per_clip": self.frames_per_clip,
            "image_size": self.image_size, "embed_dim": self.embed_dim, "scores_states": self.scores_states,
            "pooling": self.pooling,
        }

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.name}: {self.description}>"


class TorchBackbone(VideoTextBackbone):
    """Shared batching for torch models: inference mode, fp16 autocast on CUDA, normalised float32 output."""

    def __init__(self, model: torch.nn.Module, *, device: str | torch.device = "cpu", batch_size: int = 32,
                 autocast: bool = True) -> None:
        super().__init__()
        if batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        self.device = select_device(device)
        self.batch_size = int(batch_size)
        self.model = model.to(self.device).train(False).requires_grad_(False)
        self.autocast = autocast and self.device.type == "cuda"

    def _autocast(self) -> Any:
        return torch.autocast("cuda", dtype=torch.float16) if self.autocast else nullcontext()

    @abstractmethod
    def _video_batch(self, frames: torch.Tensor) -> torch.Tensor:
        """uint8[b, T, H, W, 3] on the device -> [b, D] (unnormalised)."""

    @abstractmethod
    def _text_batch(self, texts: list[str]) -> torch.Tensor:
        """b prompts -> [b, D] (unnormalised)."""

    def _check_frames(self, frames: np.ndarray) -> None:
        check_video_batch(frames, self.frames_per_clip)

    def encode_video(self, frames: np.ndarray) -> np.ndarray:
        self._check_frames(frames)
        out = []
        with torch.inference_mode(), self._autocast():
            for i in range(0, frames.shape[0], self.batch_size):
                chunk = torch.from_numpy(np.ascontiguousarray(frames[i : i + self.batch_size])).to(self.device)
                out.append(torch.nn.functional.normalize(self._video_batch(chunk).float(), dim=-1).cpu())
        if not out:
            return np.zeros((0, self.embed_dim), np.float32)
        return torch.cat(out).numpy().astype(np.float32)

    def encode_text(self, texts: Sequence[str]) -> np.ndarray:
        texts = list(texts)
        out = []
        with torch.inference_mode(), self._autocast():
            for i in range(0, len(texts), self.batch_size):
                out.append(torch.nn.functional.normalize(self._text_batch(texts[i : i + self.batch_size]).float(),
                                                         dim=-1).cpu())
        if not out:
            return np.zeros((0, self.embed_dim), np.float32)
        return torch.cat(out).numpy().astype(np.float32)
