"""The table of backbone weights (`KNOWN_WEIGHTS`) on `core.fetch`, and what only backbones need: ``clip:<model>/<tag>``
names, the files a backbone accepts in turn (viclip-l: .pth, then -hf) and the CLIP vocabulary inside open_clip.

A name resolves (`resolve_weights`, through `core.fetch.FileTable.locate`) from an explicit path (``--weights`` /
``weights=``), else its environment variable (e.g. ``MVR_HARNESS_VICLIP_L``), else a copy inside an installed
package, else the cache ``$MVR_HARNESS_CACHE/weights/<name>/<file>``. An explicit path or a set variable that names
no file, or a directory, is an error at once. A missing file raises `MissingWeightsError` naming every path tried and
the ``harness weights fetch NAME`` command, before any training starts; its hint names ``harness weights path``'s
``--weights``, and `MissingWeightsError.for_run` words it for a run (the ``--set`` of `config_key`).

`fetch_weights` downloads from the Hugging Face hub or, for S3D and R3M (not on the hub), their authors' URLs. The
table records no exact size or sha256 for these files, so a fetch checks the approximate size (parameters x 4 bytes
for fp32 checkpoints; off by more than 10% warns) and writes the measured size and sha256 to a ``<file>.json``
sidecar; a cached file that no longer matches its sidecar is refused.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any

from core.fetch import FetchError, FileSpec, FileTable, MissingFileError, cache_root
from core.registry import UnknownNameError


def weights_dir() -> Path:
    """The weights cache: ``$MVR_HARNESS_CACHE/weights`` (default ``~/.cache/mvr-harness/weights``)."""
    return cache_root() / "weights"


def slug(name: str) -> str:
    """A folder name for a weight name (``clip:ViT-H-14/laion2b`` -> ``clip-ViT-H-14-laion2b``)."""
    return re.sub(r"[^A-Za-z0-9._-]+", "-", name).strip("-")


def weight_file(name: str, filename: str, env_var: str, description: str, **fields: Any) -> FileSpec:
    """The table entry of a weight file, cached at ``<cache>/weights/<slug(name)>/<filename>``."""
    return FileSpec(kind="weights", name=name, folder=slug(name), filename=filename, env_var=env_var,
                    description=description, **fields)


def _mb(n_params: int) -> int:
    return n_params * 4


R3M_DRIVE_IDS = {18: "1A1ic-p4KtYlKXdXHcV2QV0cUzI4kn0u-", 34: "15bXD3QRhspIRacOKyWPw5y2HpoWUCEnE",
                 50: "1Xu0ssuG0N1zjZS54wmWzJ7-nb0-7XzbA"}
"""Google Drive ids of R3M's released ``model.pt`` files, from ``load_r3m`` in facebookresearch/r3m (not on the hub;
size and sha256 unknown here, so a fetch records them in the sidecar without checking)."""

KNOWN_WEIGHTS: dict[str, FileSpec] = {
    s.name: s
    for s in (
        weight_file("viclip-l", "ViClip-InternVid-10M-FLT.pth", "MVR_HARNESS_VICLIP_L",
                    "ViCLIP-L/14 InternVid-10M-FLT, InternVideo .pth (dict with a 'model' key)",
                    repo_id="OpenGVLab/ViCLIP", approx_size=_mb(427_590_145), licence="MIT"),
        weight_file("viclip-l-hf", "model.safetensors", "MVR_HARNESS_VICLIP_L_HF",
                    "ViCLIP-L/14, -hf safetensors (flat state dict); an alternative file for viclip-l",
                    repo_id="OpenGVLab/ViCLIP-L-14-hf", approx_size=_mb(427_590_145), licence="MIT"),
        weight_file("viclip-b", "model.safetensors", "MVR_HARNESS_VICLIP_B",
                    "ViCLIP-B/16 InternVid-10M-FLT, -hf safetensors (flat state dict)",
                    repo_id="OpenGVLab/ViCLIP-B-16-hf", approx_size=_mb(149_603_841), licence="MIT"),
        weight_file("clip:ViT-H-14/laion2b_s32b_b79k", "open_clip_model.safetensors", "MVR_HARNESS_CLIP_VIT_H_14",
                    "open_clip ViT-H-14 LAION-2B (VLM-RM in the MVR paper)",
                    repo_id="laion/CLIP-ViT-H-14-laion2B-s32B-b79K", approx_size=_mb(986_109_441), licence="MIT",
                    alt_filenames=("open_clip_pytorch_model.bin",)),
        weight_file("s3d-howto100m", "s3d_howto100m.pth", "MVR_HARNESS_S3D",
                    "S3D-G text-video, HowTo100M MIL-NCE (RoboCLIP); not on the hub: authors' URL",
                    url="https://www.rocq.inria.fr/cluster-willow/amiech/howto100m/s3d_howto100m.pth",
                    approx_size=_mb(31_211_336), licence="none stated"),
        weight_file("s3d-howto100m-dict", "s3d_dict.npy", "MVR_HARNESS_S3D_DICT",
                    "S3D HowTo100M word dictionary (66,250 words)",
                    url="https://www.rocq.inria.fr/cluster-willow/amiech/howto100m/s3d_dict.npy",
                    licence="none stated"),
        *(weight_file(f"r3m-{depth}", "model.pt", f"MVR_HARNESS_R3M_{depth}",
                      f"R3M ResNet-{depth} (Ego4D), R3M's model.pt ({{'r3m': DataParallel state dict}}); an image "
                      "encoder for obs.visual", url=f"https://drive.google.com/uc?export=download&confirm=t&id={gid}",
                      licence="MIT")
          for depth, gid in R3M_DRIVE_IDS.items()),
        weight_file("clip-bpe-vocab", "bpe_simple_vocab_16e6.txt.gz", "MVR_HARNESS_CLIP_BPE",
                    "CLIP BPE merges for the ViCLIP tokenizer (also shipped inside open-clip-torch)",
                    repo_id="OpenGVLab/ViCLIP-B-16-hf", licence="MIT"),
    )
}

BACKBONE_WEIGHTS: dict[str, tuple[str, ...]] = {"viclip-l": ("viclip-l", "viclip-l-hf")}
"""Backbones whose weights may come from several official files, in the order they are looked for."""


CONFIG_KEYS: dict[str, str | None] = {
    "clip-bpe-vocab": None, "s3d-howto100m-dict": None, **{f"r3m-{depth}": "obs.weights" for depth in R3M_DRIVE_IDS},
}
"""The run-config key that gives a weight file's path where it is not ``vlm.weights``: ``obs.weights`` for the
image encoders of obs.visual, None for the files a backbone reads beside its weights (only their variable)."""


def config_key(name: str) -> str | None:
    """The run-config key that takes an explicit path for weights ``name`` (``vlm.weights``), or None."""
    return CONFIG_KEYS.get(name, "vlm.weights")


class MissingWeightsError(MissingFileError, FileNotFoundError):
    """No weight file where one was looked for; the message names each path tried and the fetch command."""

    def with_override(self, override: str | None) -> str:
        """The message with its hint naming ``override`` (how the command at hand takes a path: ``--set
        vlm.weights=PATH`` for a run) instead of ``harness weights path``'s ``--weights``; None: the variable only."""
        text = str(self)
        try:
            spec = weight_spec(self.name)
        except (UnknownNameError, ValueError):
            return text
        generic = f"(or point ${spec.env_var} or {WEIGHT_FILES.explicit_flag} at an existing file)"
        if self.points_nowhere or not spec.env_var or not text.endswith(generic):
            return text
        hint = f"(or point ${spec.env_var} at an existing file" + (f", or pass {override})" if override else ")")
        return text.removesuffix(generic) + hint

    def for_run(self) -> str:
        """The message as ``harness run``/``probe``/``sweep`` print it: the ``--set`` of the key that takes the path
        (``clip:`` weights may be a backbone's or an obs.visual encoder's)."""
        key = config_key(self.name)
        override = f"--set {key}=PATH" if key else None
        if override and self.name.startswith("clip:"):
            override += " (obs.weights=PATH for an obs.visual encoder)"
        return self.with_override(override)


class WeightsVerificationError(FetchError):
    """A weight file that cannot be used: its size or hash is not the expected one, or its download failed."""


def _clip_env_var(model: str, tag: str) -> str:
    return "MVR_HARNESS_CLIP_" + re.sub(r"[^A-Za-z0-9]+", "_", f"{model}_{tag}").upper().strip("_")


def parse_clip_name(name: str) -> tuple[str, str]:
    """``clip:ViT-H-14/laion2b_s32b_b79k`` -> (``ViT-H-14``, ``laion2b_s32b_b79k``)."""
    body = name.removeprefix("clip:")
    model, sep, tag = body.partition("/")
    if not model or not sep or not tag:
        raise ValueError(f"clip backbone names look like clip:<open_clip model>/<pretrained tag>, got {name!r}")
    return model, tag


def weight_spec(name: str) -> FileSpec:
    """The entry of a known name, or one made for any ``clip:<model>/<tag>`` (hub repo found at fetch time)."""
    if name in KNOWN_WEIGHTS:
        return KNOWN_WEIGHTS[name]
    if name.startswith("clip:"):
        model, tag = parse_clip_name(name)
        return weight_file(name, "open_clip_model.safetensors", _clip_env_var(model, tag),
                           f"open_clip {model} / {tag}", alt_filenames=("open_clip_pytorch_model.bin",))
    raise UnknownNameError("weights", name, [*KNOWN_WEIGHTS, "clip:<model>/<pretrained tag>"])


def _bundled(spec: FileSpec) -> Path | str | None:
    """The CLIP BPE vocabulary inside the open_clip package (or why there is none); no other file ships."""
    if spec.name != "clip-bpe-vocab":
        return None
    from vlm.backbones.tokenizer import find_bpe_vocab

    return find_bpe_vocab() or "the copy inside the open_clip package (open-clip-torch not installed)"


def _clip_hub_repo(spec: FileSpec) -> str:
    model, tag = parse_clip_name(spec.name)
    from vlm.backbones.openclip import import_open_clip

    cfg = import_open_clip().get_pretrained_cfg(model, tag)
    repo = (cfg or {}).get("hf_hub", "").strip("/")
    if not repo:
        raise ValueError(f"open_clip knows no Hugging Face hub repository for {model} / {tag}")
    return repo


WEIGHT_FILES = FileTable(
    kind="weights", noun="weights", title="backbone weights", subject="weights for {name!r}",
    entries=KNOWN_WEIGHTS, lookup=weight_spec, error=WeightsVerificationError, missing=MissingWeightsError,
    explicit_flag="--weights", file_noun="weight file", shipped_where="bundled copy", shipped_copy=_bundled,
    hub_repo=_clip_hub_repo, alternates=BACKBONE_WEIGHTS, check_overrides=False,
)
"""The weights as a `core.fetch.FileTable`: what ``harness weights`` lists, locates and fetches."""


def resolve_weights(name: str, explicit: str | os.PathLike | None = None) -> Path:
    """The weight file for ``name``: explicit path, then ``$ENV_VAR``, then a bundled copy, then the cache."""
    return WEIGHT_FILES.locate(name, explicit)[1]


def resolve_backbone_weights(name: str, explicit: str | os.PathLike | None = None, download: bool = False) -> Path:
    """A backbone's weight file, trying each official file it accepts (viclip-l: .pth, then -hf).

    ``download=True`` fetches the first of them into the cache when none is found (instead of failing), unless an
    explicit path or a set variable names no file.
    """
    return WEIGHT_FILES.resolve(name, explicit, download)


def fetch_weights(name: str, *, force: bool = False) -> Path:
    """Download ``name`` into the cache (hub or URL, with progress), verify it and record a sidecar."""
    return WEIGHT_FILES.fetch(name, force=force)
