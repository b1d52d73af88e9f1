"""A tiny open_clip model config (same architecture as CLIP ViT, reduced width) and the ``open_clip`` fixture.

Shared by the CLIP backbone and image-encoder tests; importing the fixture into a test module makes it available
there. open_clip is imported with a stand-in for the torchvision names it needs at import time when torchvision
is absent (the harness never uses torchvision).
"""

from __future__ import annotations

import enum
import importlib.util
import json
import sys
import types
from collections.abc import Iterator

import pytest
import torch

TINY_NAME = "Tiny-ViT-Test"
TINY_CFG = {"embed_dim": 16, "vision_cfg": {"image_size": 32, "layers": 2, "width": 32, "patch_size": 8,
                                            "head_width": 16},
            "text_cfg": {"context_length": 77, "vocab_size": 49408, "width": 32, "heads": 2, "layers": 2}}


def _fake_torchvision() -> dict[str, types.ModuleType]:
    """Just the names open_clip imports from torchvision at import time (classes that refuse to be used)."""

    class _Unavailable:
        def __init__(self, *args: object, **kwargs: object) -> None:
            raise RuntimeError("torchvision stand-in (tests only): not implemented")

    class InterpolationMode(enum.Enum):
        NEAREST = "nearest"
        BILINEAR = "bilinear"
        BICUBIC = "bicubic"

    tv, ops, misc = (types.ModuleType(n) for n in ("torchvision", "torchvision.ops", "torchvision.ops.misc"))
    tr, fn = types.ModuleType("torchvision.transforms"), types.ModuleType("torchvision.transforms.functional")
    tv.__version__ = "0.0-test-stand-in"
    misc.FrozenBatchNorm2d = type("FrozenBatchNorm2d", (torch.nn.Module,), {})
    for name in ("Normalize", "Compose", "RandomResizedCrop", "ToTensor", "Resize", "CenterCrop", "ColorJitter",
                 "Grayscale"):
        setattr(tr, name, type(name, (_Unavailable,), {}))
    tr.InterpolationMode, tr.functional, tv.transforms, tv.ops, ops.misc = InterpolationMode, fn, tr, ops, misc
    return {m.__name__: m for m in (tv, ops, misc, tr, fn)}


@pytest.fixture(scope="module")
def open_clip(tmp_path_factory: pytest.TempPathFactory) -> Iterator[types.ModuleType]:
    if importlib.util.find_spec("open_clip") is None:
        pytest.skip("open_clip is not installed")
    injected: list[str] = []
    if importlib.util.find_spec("torchvision") is None:
        for name, mod in _fake_torchvision().items():
            sys.modules[name] = mod
            injected.append(name)
    try:
        import open_clip as oc
    except ImportError as e:  # e.g. a torchvision build that does not match torch
        pytest.skip(f"open_clip does not import here: {e}")
    cfg_file = tmp_path_factory.mktemp("open_clip_cfg") / f"{TINY_NAME}.json"
    cfg_file.write_text(json.dumps(TINY_CFG))
    oc.add_model_config(cfg_file)
    yield oc
    for name in injected:
        sys.modules.pop(name, None)
