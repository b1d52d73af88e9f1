"""VLM backbones behind one interface (`VideoTextBackbone`) and one registry (``harness list backbones``).

Names: ``viclip-l``, ``viclip-b``, ``s3d-howto100m``, ``synthetic`` (a test instrument, not a VLM) and
any ``clip:<open_clip model>/<pretrained tag>``; the registry lists ``clip:ViT-H-14/laion2b_s32b_b79k``
(VLM-RM's model in the MVR paper) as the CLIP entry. Model code is imported only when a backbone is built.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from core.registry import Registry, UnknownNameError

if TYPE_CHECKING:  # torch is imported only when a backbone is built, so listing stays fast
    from vlm.backbones.base import VideoTextBackbone

BackboneFactory = Callable[..., "VideoTextBackbone"]
BACKBONES: Registry[BackboneFactory] = Registry("backbone")
DEFAULT_CLIP = "clip:ViT-H-14/laion2b_s32b_b79k"


def _viclip(variant: str) -> BackboneFactory:
    def factory(**kw: Any) -> VideoTextBackbone:
        from vlm.backbones.viclip import make_viclip

        return make_viclip(variant, **kw)

    return factory


def _s3d(**kw: Any) -> VideoTextBackbone:
    from vlm.backbones.s3d import make_s3d

    return make_s3d(**kw)


def _synthetic(**kw: Any) -> VideoTextBackbone:
    from vlm.backbones.synthetic import make_synthetic

    return make_synthetic(**kw)


def _clip(name: str) -> BackboneFactory:
    def factory(**kw: Any) -> VideoTextBackbone:
        from vlm.backbones.clip import make_clip

        return make_clip(name, **kw)

    return factory


BACKBONES.register("viclip-l", _viclip("l"), "ViCLIP-L/14 (InternVid): joint space-time ViT, 8 frames, 768-d")
BACKBONES.register("viclip-b", _viclip("b"), "ViCLIP-B/16 (InternVid): joint space-time ViT, 8 frames, 512-d")
BACKBONES.register(DEFAULT_CLIP, _clip(DEFAULT_CLIP),
                   "open_clip ViT-H-14 LAION-2B, per-frame, mean-pooled (any clip:<model>/<tag> works)")
BACKBONES.register("s3d-howto100m", _s3d, "S3D-G HowTo100M MIL-NCE (RoboCLIP): 32 frames, word-dictionary text, 512-d")
BACKBONES.register("synthetic", _synthetic,
                   "synthetic (test instrument, not a VLM): task progress of states + view bias + noise")


def backbone_factory(name: str) -> BackboneFactory:
    """The factory for a name; any ``clip:<model>/<tag>`` is accepted, other unknown names list the valid ones."""
    if name == "clip":
        name = DEFAULT_CLIP
    if name.startswith("clip:") and name not in BACKBONES:
        from vlm.backbones.weights import parse_clip_name

        parse_clip_name(name)
        return _clip(name)
    try:
        return BACKBONES.get(name)
    except UnknownNameError:
        raise UnknownNameError("backbone", name, [*BACKBONES.names(), "clip:<model>/<tag>"]) from None


def make_backbone(name: str, *, device: str = "cpu", batch_size: int = 32, weights: str | None = None,
                  task: Any = None, **options: Any) -> VideoTextBackbone:
    """Build a backbone by name: weights resolve from ``weights``, its env var, then the cache (else a clear error).

    ``device``: ``"cpu"``, ``"cuda[:i]"`` or ``"auto"``. ``options`` go to the backbone's factory, e.g.
    ``download=True`` (fetch missing weights from the hub instead of failing), ``random_weights=True``
    (benchmarks only), ``config=`` (reduced test models), ``view_bias=`` / ``noise=`` / ``seed=`` (synthetic).
    """
    factory = backbone_factory(name)
    return factory(device=device, batch_size=batch_size, weights=weights, task=task, **options)


def __getattr__(name: str) -> Any:
    if name in ("VideoTextBackbone", "cosine_similarity", "select_device"):
        from vlm.backbones import base

        return getattr(base, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["BACKBONES", "DEFAULT_CLIP", "VideoTextBackbone", "backbone_factory", "cosine_similarity", "make_backbone",
           "select_device"]
