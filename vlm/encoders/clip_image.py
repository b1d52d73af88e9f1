"""open_clip image towers as `ImageEncoder` s: the ``clip:<model>/<tag>`` backbone's model and preprocessing.

The model, its weights (resolved and loaded strictly by `vlm.backbones.clip.make_clip`) and its eval
preprocessing are the CLIP backbone's; only the image tower runs. Embeddings are L2-normalised, as CLIP's
image-text space is compared by cosine.
"""

from __future__ import annotations

import numpy as np

from vlm.backbones.clip import ClipBackbone, make_clip
from vlm.encoders.base import ImageEncoder, check_frames


class ClipImageEncoder(ImageEncoder):
    """The image tower of a `ClipBackbone`: ``encode_image`` of each frame, normalised."""

    def __init__(self, backbone: ClipBackbone) -> None:
        self.backbone = backbone
        self.name, self.embed_dim, self.image_size = backbone.name, backbone.embed_dim, backbone.image_size
        self.weights = str(backbone.weights_path) if backbone.weights_path else "random"
        self.description = backbone.description.replace(", per-frame, mean-pooled", ", image tower")

    def encode(self, frames: np.ndarray) -> np.ndarray:
        check_frames(frames)
        return self.backbone.encode_video(frames[:, None])  # one frame per clip: its normalised embedding


def make_clip_image(name: str, *, device: str = "cpu", weights: str | None = None,
                    random_weights: bool = False) -> ClipImageEncoder:
    """``clip:<model>/<tag>`` as an image encoder (``random_weights=True``: benchmarks and tests only)."""
    return ClipImageEncoder(make_clip(name, device=device, weights=weights, random_weights=random_weights,
                                      batch_size=256))
