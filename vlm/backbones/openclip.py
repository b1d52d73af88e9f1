"""Importing open_clip with an error that says how to install it (used by the CLIP backbone and the weights table)."""

from __future__ import annotations

from typing import Any

import torch


def import_open_clip() -> Any:
    """``open_clip``, or an ImportError that says how to install it."""
    try:
        import open_clip
    except ImportError as e:
        raise ImportError(
            f"clip:* backbones need open_clip and a torchvision matching your torch ({torch.__version__}): "
            "pip install open-clip-torch torchvision (on CPU-only machines install torchvision from the same "
            f"index as torch). Import failed with: {e}"
        ) from e
    return open_clip
