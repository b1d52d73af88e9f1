"""VLM backbones behind one interface (`VideoTextBackbone`) and one registry (``harness list backbones``).

Names: ``viclip-l``, ``viclip-b``, ``s3d-howto100m``, ``synthetic`` (a test instrument, not a VLM) and
any ``clip:<open_clip model>/<pretrained tag>``; the registry lists ``clip:ViT-H-14/laion2b_s32b_b79k``
(VLM-RM's model in the MVR paper) as the CLIP entry. Model code is imported only when a backbone is built.

A backbone is one module and one `register_backbone` call; its own options, if any, are a config section it
registers with it (``synthetic.*``, `core.config_sections`), which `backbone_options` turns into its factory's
keyword options, so the run's machinery never names a backbone.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import fields
from typing import TYPE_CHECKING, Any

from core.config_sections import SECTIONS, register_section
from core.registry import Registry, UnknownNameError
from vlm.backbones.synthetic_options import SyntheticOptions

if TYPE_CHECKING:  # torch is imported only when a backbone is built, so listing stays fast
    from vlm.backbones.base import VideoTextBackbone

BackboneFactory = Callable[..., "VideoTextBackbone"]
BACKBONES: Registry[BackboneFactory] = Registry("backbone")
BACKBONE_OPTIONS: Registry[str] = Registry("backbone options section")
"""Backbone name -> the config section of its own options (``synthetic``), for backbones that have one."""
DEFAULT_CLIP = "clip:ViT-H-14/laion2b_s32b_b79k"


def register_backbone(name: str, factory: BackboneFactory, description: str = "", *,
                      options: type | None = None) -> BackboneFactory:
    """Register a backbone's factory and, with ``options`` (a frozen dataclass whose ``SECTION`` names it), its
    options section: every run's ``<SECTION>.*`` keys, owned by ``backbone <name>`` (see `backbone_options`)."""
    if name in BACKBONES:
        raise ValueError(f"backbone {name!r} is already registered")
    if options is not None:
        register_section(options, f"backbone {name!r}", f"options of backbone {name}")
        BACKBONE_OPTIONS.register(name, str(getattr(options, "SECTION", "")))
    return BACKBONES.register(name, factory, description)


def unregister_backbone(name: str) -> None:
    """Remove a backbone registered at run time (a test's toy), with its options section."""
    BACKBONES.remove(name)
    if name in BACKBONE_OPTIONS:
        SECTIONS.remove(BACKBONE_OPTIONS.get(name))
        BACKBONE_OPTIONS.remove(name)


def options_section(name: str) -> str | None:
    """The config section of backbone ``name``'s own options (``synthetic``), or None where it has none."""
    return BACKBONE_OPTIONS.get(name) if name in BACKBONE_OPTIONS else None


def backbone_sections() -> tuple[str, ...]:
    """The config sections of every registered backbone's options (keys that only runs reading a VLM use)."""
    return tuple(e.obj for e in BACKBONE_OPTIONS.entries())


def backbone_options(name: str, config: Any) -> dict[str, Any]:
    """The keyword options backbone ``name`` takes from a run's ``config`` (a `RunConfig`): its options section's
    ``factory_options(config.seed)`` where the class defines one, else the section's fields by name; {} for a
    backbone without a section. A config built without the section (a bare ``RunConfig()``) gets its defaults."""
    section = options_section(name)
    if section is None:
        return {}
    options = getattr(config, section, None)
    if options is None:
        options = SECTIONS.get(section).config()
    if hasattr(options, "factory_options"):
        return dict(options.factory_options(int(config.seed)))
    return {f.name: getattr(options, f.name) for f in fields(options)}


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


register_backbone("viclip-l", _viclip("l"), "ViCLIP-L/14 (InternVid): joint space-time ViT, 8 frames, 768-d")
register_backbone("viclip-b", _viclip("b"), "ViCLIP-B/16 (InternVid): joint space-time ViT, 8 frames, 512-d")
register_backbone(DEFAULT_CLIP, _clip(DEFAULT_CLIP),
                  "open_clip ViT-H-14 LAION-2B, per-frame, mean-pooled (any clip:<model>/<tag> works)")
register_backbone("s3d-howto100m", _s3d, "S3D-G HowTo100M MIL-NCE (RoboCLIP): 32 frames, word-dictionary text, 512-d")
register_backbone("synthetic", _synthetic,
                  "synthetic (test instrument, not a VLM): task progress of states + view bias + noise",
                  options=SyntheticOptions)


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
    (benchmarks only), ``config=`` (reduced test models), or a run's options section (`backbone_options`:
    ``view_bias=`` / ``noise=`` / ``seed=`` of the synthetic one).
    """
    factory = backbone_factory(name)
    return factory(device=device, batch_size=batch_size, weights=weights, task=task, **options)


def __getattr__(name: str) -> Any:
    if name in ("VideoTextBackbone", "cosine_similarity", "select_device"):
        from vlm.backbones import base

        return getattr(base, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["BACKBONES", "BACKBONE_OPTIONS", "DEFAULT_CLIP", "VideoTextBackbone", "backbone_factory",
           "backbone_options", "backbone_sections", "cosine_similarity", "make_backbone", "options_section",
           "register_backbone", "select_device", "unregister_backbone"]
