"""Frozen image encoders for visual observations (``obs.visual=<encoder>[:view]``; ``harness list encoders``).

Names: ``test`` (a fixed random projection, no weights), ``r3m-18``, ``r3m-34``, ``r3m-50`` (R3M's released
ResNets; weights like every backbone's: ``harness weights list``) and any ``clip:<open_clip model>/<tag>``
(the image tower of the CLIP backbone). Model code is imported only when an encoder is built.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from core.registry import Registry, UnknownNameError

if TYPE_CHECKING:
    from vlm.encoders.base import ImageEncoder

EncoderFactory = Callable[..., "ImageEncoder"]
ENCODERS: Registry[EncoderFactory] = Registry("encoder")
CLIP_PATTERN = "clip:<model>/<tag>"


def _test(*, device: str = "cpu", weights: str | None = None, random_weights: bool = False) -> ImageEncoder:
    from vlm.encoders.fixed import ProjectionEncoder

    del device, weights, random_weights  # nothing to place or load
    return ProjectionEncoder()


def _r3m(depth: int) -> EncoderFactory:
    def factory(**kw: Any) -> ImageEncoder:
        from vlm.encoders.r3m import make_r3m

        return make_r3m(depth)(**kw)

    return factory


def _clip(name: str) -> EncoderFactory:
    def factory(**kw: Any) -> ImageEncoder:
        from vlm.encoders.clip_image import make_clip_image

        return make_clip_image(name, **kw)

    return factory


ENCODERS.register("test", _test, "test instrument: fixed random projection of an 8x8 sample of the frame, 16-d; "
                                 "no weights")
for _depth, _dim in ((18, 512), (34, 512), (50, 2048)):
    ENCODERS.register(f"r3m-{_depth}", _r3m(_depth), f"R3M ResNet-{_depth} (Ego4D; facebookresearch/r3m), {_dim}-d")


def split_visual(text: str) -> tuple[str, str | None]:
    """``"r3m-50:corner2"`` -> (``r3m-50``, ``corner2``); ``"clip:ViT-B-32/openai"`` -> (that, None).

    The view is the part after the last ``:`` unless it holds a ``/`` (then it is a CLIP tag and there is no view).
    """
    head, sep, tail = text.rpartition(":")
    if not sep or "/" in tail or head in ("", "clip"):
        return text, None
    return head, tail


def encoder_factory(name: str) -> EncoderFactory:
    """The factory of an encoder name (any ``clip:<model>/<tag>`` too); else an UnknownNameError listing them."""
    if name.startswith("clip:"):
        from vlm.backbones.weights import parse_clip_name

        parse_clip_name(name)
        return _clip(name)
    try:
        return ENCODERS.get(name)
    except UnknownNameError:
        raise UnknownNameError("encoder", name, [*ENCODERS.names(), CLIP_PATTERN]) from None


def make_encoder(name: str, *, device: str = "cpu", weights: str | None = None,
                 random_weights: bool = False) -> ImageEncoder:
    """Build an encoder by name; weights resolve from ``weights``, the env var, then the cache (else one error)."""
    return encoder_factory(name)(device=device, weights=weights, random_weights=random_weights)


__all__ = ["CLIP_PATTERN", "ENCODERS", "encoder_factory", "make_encoder", "split_visual"]
