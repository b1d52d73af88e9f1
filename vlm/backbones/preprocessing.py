"""Frame preprocessing in plain torch (no torchvision): uint8 video batches to normalised model input.

- ViCLIP: resize to 224 x 224, /255, ImageNet mean/std (its reference demo; MuJoCo frames are RGB
  already, so no BGR flip).
- CLIP (open_clip): open_clip's eval transform for the tag's ``resize_mode`` (default: bicubic resize of
  the shorter side to the model size and centre crop; ``squash``: resize to S x S; ``longest``: longer side
  to S and pad), /255, the tag's mean/std (re-implemented so the harness never imports torchvision).
- S3D: /255 only (inputs in [0, 1]; ``pixels="raw"`` keeps 0-255, as RoboCLIP's MetaWorld code feeds
  it), centre square crop, resize to the configured size.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)
OPENAI_CLIP_MEAN = (0.48145466, 0.4578275, 0.40821073)
OPENAI_CLIP_STD = (0.26862954, 0.26130258, 0.27577711)


def check_video_batch(frames: np.ndarray | torch.Tensor, n_frames: int | None = None) -> None:
    """Raise unless ``frames`` is uint8[B, T, H, W, 3] (with T == n_frames when given)."""
    if frames.ndim != 5 or frames.shape[-1] != 3:
        raise ValueError(f"expected frames uint8[B, T, H, W, 3], got shape {tuple(frames.shape)}")
    if frames.dtype not in (np.uint8, torch.uint8):
        raise ValueError(f"expected uint8 frames, got {frames.dtype}")
    if n_frames is not None and frames.shape[1] != n_frames:
        raise ValueError(f"this backbone takes exactly {n_frames} frames per clip, got {frames.shape[1]}")


def to_float_nchw(frames: torch.Tensor) -> torch.Tensor:
    """uint8[N, H, W, 3] -> float32[N, 3, H, W] in [0, 1]."""
    return frames.permute(0, 3, 1, 2).float().div_(255.0)


def normalize(x: torch.Tensor, mean: tuple[float, ...], std: tuple[float, ...]) -> torch.Tensor:
    """Per-channel (x - mean) / std over dim 1 of [N, 3, H, W]."""
    m = torch.tensor(mean, dtype=x.dtype, device=x.device).view(1, 3, 1, 1)
    s = torch.tensor(std, dtype=x.dtype, device=x.device).view(1, 3, 1, 1)
    return (x - m) / s


def resize(x: torch.Tensor, size: tuple[int, int], mode: str = "bilinear") -> torch.Tensor:
    """Resize [N, 3, H, W] to ``size`` (no-op when already that size), antialiased when shrinking."""
    if tuple(x.shape[-2:]) == tuple(size):
        return x
    kwargs = {"align_corners": False} if mode in ("bilinear", "bicubic") else {}
    return F.interpolate(x, size=size, mode=mode, antialias=mode in ("bilinear", "bicubic"), **kwargs)


def center_crop(x: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    """Crop the centre ``size`` of [N, 3, H, W] (rounding the offsets like torchvision's CenterCrop)."""
    h, w = x.shape[-2:]
    th, tw = size
    if th > h or tw > w:
        raise ValueError(f"cannot centre-crop {th}x{tw} from {h}x{w}")
    top, left = int(round((h - th) / 2.0)), int(round((w - tw) / 2.0))
    return x[..., top : top + th, left : left + tw]


def viclip_preprocess(frames: torch.Tensor, image_size: int = 224) -> torch.Tensor:
    """uint8[B, T, H, W, 3] -> float[B, 3, T, S, S]: resize to S x S, /255, ImageNet mean/std."""
    b, t = frames.shape[:2]
    x = to_float_nchw(frames.reshape(b * t, *frames.shape[2:]))
    x = normalize(resize(x, (image_size, image_size)), IMAGENET_MEAN, IMAGENET_STD)
    return x.reshape(b, t, 3, image_size, image_size).permute(0, 2, 1, 3, 4)


CLIP_RESIZE_MODES = ("shortest", "longest", "squash")
"""open_clip's eval resize modes (the pretrained tag's ``resize_mode``): shorter side to S then centre crop;
longer side to S then centre pad with black; or a plain resize to S x S."""


def clip_preprocess(
    images: torch.Tensor, image_size: int = 224, mean: tuple[float, ...] = OPENAI_CLIP_MEAN,
    std: tuple[float, ...] = OPENAI_CLIP_STD, interpolation: str = "bicubic", resize_mode: str = "shortest",
) -> torch.Tensor:
    """uint8[N, H, W, 3] -> float[N, 3, S, S]: open_clip's eval transform for ``resize_mode``, /255, mean/std.

    Sizes round as torchvision's and open_clip's do (shortest: the long side ``int(S * long / short)``;
    longest: each side ``round(side / ratio)``); bicubic overshoot is clamped back to [0, 1] like PIL's uint8.
    """
    if resize_mode not in CLIP_RESIZE_MODES:
        raise ValueError(f"CLIP resize_mode {resize_mode!r} unknown; valid: {', '.join(CLIP_RESIZE_MODES)}")
    mode = "bilinear" if interpolation == "bilinear" else "bicubic"  # open_clip: "random" is bicubic at eval
    x = to_float_nchw(images)
    h, w = x.shape[-2:]
    if resize_mode == "squash":
        new = (image_size, image_size)
    elif resize_mode == "shortest":
        short, long = min(h, w), max(h, w)
        long_new = int(image_size * long / short)
        new = (image_size, long_new) if h <= w else (long_new, image_size)
    else:
        ratio = max(h / image_size, w / image_size)
        new = (max(1, round(h / ratio)), max(1, round(w / ratio)))
    if (h, w) != new:
        x = resize(x, new, mode=mode).clamp_(0.0, 1.0)
    if resize_mode == "longest":
        x = center_pad(x, (image_size, image_size))
    x = center_crop(x, (image_size, image_size))
    return normalize(x, mean, std)


def center_pad(x: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    """Pad [N, 3, H, W] with zeros (black) to at least ``size``, the odd pixel right/bottom (open_clip's)."""
    h, w = x.shape[-2:]
    ph, pw = max(0, size[0] - h), max(0, size[1] - w)
    if not ph and not pw:
        return x
    return F.pad(x, (pw // 2, (pw + 1) // 2, ph // 2, (ph + 1) // 2))


S3D_PIXELS = ("unit", "raw")
"""S3D input ranges: ``unit`` [0, 1] (S3D's README, RoboCLIP's kitchen wrapper), ``raw`` 0-255 (RoboCLIP's
MetaWorld code)."""


def s3d_preprocess(frames: torch.Tensor, image_size: int = 224, pixels: str = "unit") -> torch.Tensor:
    """uint8[B, T, H, W, 3] -> float[B, 3, T, S, S] in [0, 1] (``raw``: 0-255): centre square crop, resize to S."""
    if pixels not in S3D_PIXELS:
        raise ValueError(f"S3D pixels {pixels!r} unknown; valid: {', '.join(S3D_PIXELS)}")
    b, t, h, w = frames.shape[:4]
    x = to_float_nchw(frames.reshape(b * t, h, w, 3))
    if pixels == "raw":
        x = x.mul_(255.0)  # the exact uint8 values: x / 255 * 255 rounds back to the integer in float32
    side = min(h, w)
    x = resize(center_crop(x, (side, side)), (image_size, image_size))
    return x.reshape(b, t, 3, image_size, image_size).permute(0, 2, 1, 3, 4)
