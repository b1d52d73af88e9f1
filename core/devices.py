"""Torch device choice shared by the backbones and the methods' model fits."""

from __future__ import annotations

import torch

from core.config import ConfigError


def select_device(device: str | torch.device = "cpu") -> torch.device:
    """``"auto"`` picks CUDA when available, else CPU; anything else is passed to ``torch.device``."""
    if str(device) == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    dev = torch.device(device)
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise RuntimeError(f"device {device!r} requested but CUDA is not available; use device='cpu' or 'auto'")
    return dev


def check_device(key: str, device: str) -> None:
    """``device`` (auto, cpu, cuda or cuda:N) exists on this machine; else a ConfigError naming ``key`` and the
    devices that do."""
    if device in ("auto", "cpu"):
        return
    n = torch.cuda.device_count() if torch.cuda.is_available() else 0
    index = 0 if device == "cuda" else int(device.partition(":")[2] or 0)
    if index < n:
        return
    valid = ", ".join(["auto", "cpu", *(["cuda"] if n else []), *(f"cuda:{i}" for i in range(n))])
    what = "CUDA is not available on this machine" if n == 0 else f"this machine has {n} CUDA device(s)"
    raise ConfigError(f"{key}={device!r}: {what}; valid devices here: {valid}")
