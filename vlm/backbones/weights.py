"""Where backbone weights come from: a table of known files, resolution, download and the ``weights`` CLI.

Resolution order for a name (`resolve_weights`): an explicit path (``--weights`` / ``weights=``), else
the name's environment variable (e.g. ``MVR_HARNESS_VICLIP_L``), else the local cache
``$MVR_HARNESS_CACHE/weights/<name>/<file>`` (default ``~/.cache/mvr-harness``). An explicit path or a
set variable that points at nothing, or at a directory, is an error at once (no silent fallback; a directory
names the file expected in it). A missing file raises `MissingWeightsError` naming every path tried and the
``harness weights fetch NAME`` command, before any training starts.

``fetch`` downloads from the Hugging Face hub (``huggingface_hub``, with its progress bar) or, for the
S3D and R3M files that are not on the hub, from their authors' URLs (with a tqdm progress bar), then verifies
the file: exact size and sha256 where the table knows them (none are recorded yet: the values were not
available when this table was written, so they are ``None``), else an approximate size (parameter count
x 4 bytes for fp32 checkpoints) that warns when off by more than 10%. The measured size and sha256 go
to a ``<file>.json`` sidecar, and a cached file that no longer matches its sidecar is refused.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import sys
import time
import urllib.request
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from core.assets import CACHE_ENV, cache_root, sha256_file
from core.registry import UnknownNameError

APPROX_TOLERANCE = 0.10


def cache_dir() -> Path:
    """The harness cache root: ``$MVR_HARNESS_CACHE`` or ``~/.cache/mvr-harness`` (`core.assets.cache_root`)."""
    return cache_root()


def weights_dir() -> Path:
    return cache_dir() / "weights"


def slug(name: str) -> str:
    """A folder name for a weight name (``clip:ViT-H-14/laion2b`` -> ``clip-ViT-H-14-laion2b``)."""
    return re.sub(r"[^A-Za-z0-9._-]+", "-", name).strip("-")


@dataclass(frozen=True)
class WeightSpec:
    """One downloadable weight file: where it lives, how it is found locally and how it is checked."""

    name: str
    filename: str
    env_var: str
    description: str
    repo_id: str | None = None
    """Hugging Face hub repository (None: not on the hub, see ``url``)."""
    revision: str | None = None
    url: str | None = None
    """Direct download URL for files that are not on the hub."""
    size: int | None = None
    """Exact size in bytes, verified when known."""
    sha256: str | None = None
    """Exact SHA-256, verified when known."""
    approx_size: int | None = None
    """Expected size within 10% (parameters x 4 bytes); a mismatch warns."""
    licence: str = ""
    alt_filenames: tuple[str, ...] = field(default_factory=tuple)
    """Other names the same weights may be stored under (e.g. open_clip's .bin beside .safetensors)."""

    @property
    def cache_folder(self) -> Path:
        return weights_dir() / slug(self.name)

    @property
    def cache_path(self) -> Path:
        return self.cache_folder / self.filename

    @property
    def fetch_command(self) -> str:
        return f"harness weights fetch {self.name}"

    @property
    def source(self) -> str:
        if self.repo_id:
            return f"hf://{self.repo_id}/{self.filename}"
        return self.url or "(open_clip pretrained registry)"


def _mb(n_params: int) -> int:
    return n_params * 4


R3M_DRIVE_IDS = {18: "1A1ic-p4KtYlKXdXHcV2QV0cUzI4kn0u-", 34: "15bXD3QRhspIRacOKyWPw5y2HpoWUCEnE",
                 50: "1Xu0ssuG0N1zjZS54wmWzJ7-nb0-7XzbA"}
"""Google Drive ids of R3M's released ``model.pt`` files, from ``load_r3m`` in facebookresearch/r3m (not on the hub;
size and sha256 unknown here, so a fetch records them in the sidecar without checking)."""

KNOWN_WEIGHTS: dict[str, WeightSpec] = {
    s.name: s
    for s in (
        WeightSpec("viclip-l", "ViClip-InternVid-10M-FLT.pth", "MVR_HARNESS_VICLIP_L",
                   "ViCLIP-L/14 InternVid-10M-FLT, InternVideo .pth (dict with a 'model' key)",
                   repo_id="OpenGVLab/ViCLIP", approx_size=_mb(427_590_145), licence="MIT"),
        WeightSpec("viclip-l-hf", "model.safetensors", "MVR_HARNESS_VICLIP_L_HF",
                   "ViCLIP-L/14, -hf safetensors (flat state dict); an alternative file for viclip-l",
                   repo_id="OpenGVLab/ViCLIP-L-14-hf", approx_size=_mb(427_590_145), licence="MIT"),
        WeightSpec("viclip-b", "model.safetensors", "MVR_HARNESS_VICLIP_B",
                   "ViCLIP-B/16 InternVid-10M-FLT, -hf safetensors (flat state dict)",
                   repo_id="OpenGVLab/ViCLIP-B-16-hf", approx_size=_mb(149_603_841), licence="MIT"),
        WeightSpec("clip:ViT-H-14/laion2b_s32b_b79k", "open_clip_model.safetensors", "MVR_HARNESS_CLIP_VIT_H_14",
                   "open_clip ViT-H-14 LAION-2B (VLM-RM in the MVR paper)",
                   repo_id="laion/CLIP-ViT-H-14-laion2B-s32B-b79K", approx_size=_mb(986_109_441), licence="MIT",
                   alt_filenames=("open_clip_pytorch_model.bin",)),
        WeightSpec("s3d-howto100m", "s3d_howto100m.pth", "MVR_HARNESS_S3D",
                   "S3D-G text-video, HowTo100M MIL-NCE (RoboCLIP); not on the hub: authors' URL",
                   url="https://www.rocq.inria.fr/cluster-willow/amiech/howto100m/s3d_howto100m.pth",
                   approx_size=_mb(31_211_336), licence="none stated"),
        WeightSpec("s3d-howto100m-dict", "s3d_dict.npy", "MVR_HARNESS_S3D_DICT",
                   "S3D HowTo100M word dictionary (66,250 words)",
                   url="https://www.rocq.inria.fr/cluster-willow/amiech/howto100m/s3d_dict.npy", licence="none stated"),
        *(WeightSpec(f"r3m-{depth}", "model.pt", f"MVR_HARNESS_R3M_{depth}",
                     f"R3M ResNet-{depth} (Ego4D), R3M's model.pt ({{'r3m': DataParallel state dict}}); an image "
                     "encoder for obs.visual", url=f"https://drive.google.com/uc?export=download&confirm=t&id={gid}",
                     licence="MIT")
          for depth, gid in R3M_DRIVE_IDS.items()),
        WeightSpec("clip-bpe-vocab", "bpe_simple_vocab_16e6.txt.gz", "MVR_HARNESS_CLIP_BPE",
                   "CLIP BPE merges for the ViCLIP tokenizer (also shipped inside open-clip-torch)",
                   repo_id="OpenGVLab/ViCLIP-B-16-hf", licence="MIT"),
    )
}

BACKBONE_WEIGHTS: dict[str, tuple[str, ...]] = {"viclip-l": ("viclip-l", "viclip-l-hf")}
"""Backbones whose weights may come from several official files, in the order they are looked for."""


class MissingWeightsError(FileNotFoundError):
    """No weight file where one was looked for; the message names each path tried and the fetch command."""

    def __init__(self, name: str, tried: list[str], fetch_command: str, env_var: str | None = None) -> None:
        self.name, self.tried, self.fetch_command = name, tried, fetch_command
        lines = [f"weights for {name!r} not found. Tried:"] + [f"  - {t}" for t in tried]
        hint = f"Download them with:  {fetch_command}"
        if env_var:
            hint += f"   (or point ${env_var} or --weights at an existing file)"
        super().__init__("\n".join([*lines, hint]))

    def __str__(self) -> str:
        return str(self.args[0])


class WeightsVerificationError(RuntimeError):
    """A weight file whose size or hash is not the expected one."""


def _clip_env_var(model: str, tag: str) -> str:
    return "MVR_HARNESS_CLIP_" + re.sub(r"[^A-Za-z0-9]+", "_", f"{model}_{tag}").upper().strip("_")


def weight_spec(name: str) -> WeightSpec:
    """The spec of a known name, or one made for any ``clip:<model>/<tag>`` (hub repo found at fetch time)."""
    if name in KNOWN_WEIGHTS:
        return KNOWN_WEIGHTS[name]
    if name.startswith("clip:"):
        model, tag = parse_clip_name(name)
        return WeightSpec(name, "open_clip_model.safetensors", _clip_env_var(model, tag),
                          f"open_clip {model} / {tag}", alt_filenames=("open_clip_pytorch_model.bin",))
    raise UnknownNameError("weights", name, [*KNOWN_WEIGHTS, "clip:<model>/<pretrained tag>"])


def parse_clip_name(name: str) -> tuple[str, str]:
    """``clip:ViT-H-14/laion2b_s32b_b79k`` -> (``ViT-H-14``, ``laion2b_s32b_b79k``)."""
    body = name.removeprefix("clip:")
    model, sep, tag = body.partition("/")
    if not model or not sep or not tag:
        raise ValueError(f"clip backbone names look like clip:<open_clip model>/<pretrained tag>, got {name!r}")
    return model, tag


def _bundled(name: str) -> list[Path]:
    """Copies that ship inside installed packages (the CLIP BPE vocabulary inside open_clip)."""
    if name != "clip-bpe-vocab":
        return []
    from vlm.backbones.tokenizer import find_bpe_vocab

    found = find_bpe_vocab()
    return [found] if found is not None else []


def _cached(spec: WeightSpec) -> list[Path]:
    return [spec.cache_folder / f for f in (spec.filename, *spec.alt_filenames)]


POINTS_NOWHERE = ("no such file", "is a directory")
"""What a tried explicit path or environment variable says when it points at no file (no fallback then)."""


def _not_a_file(p: Path, where: str, spec: WeightSpec) -> str:
    """What an explicit path or env var that is no file is, for the tried list (a directory: the file expected)."""
    if p.is_dir():
        names = (spec.filename, *spec.alt_filenames)
        inside = next((p / n for n in names if (p / n).is_file()), None)
        hint = f"; it holds {inside}: give that path" if inside else ""
        return f"{p} ({where}: is a directory; expected the weight file itself, e.g. {' or '.join(names)}{hint})"
    return f"{p} ({where}: no such file)"


def _points_nowhere(tried: list[str]) -> bool:
    return any(marker in t for t in tried for marker in POINTS_NOWHERE)


def resolve_weights(name: str, explicit: str | os.PathLike | None = None) -> Path:
    """The weight file for ``name``: explicit path, then ``$ENV_VAR``, then the cache (see module doc)."""
    spec = weight_spec(name)
    if explicit:
        p = Path(explicit).expanduser()
        if p.is_file():
            return p
        raise MissingWeightsError(name, [_not_a_file(p, "explicit path", spec)], spec.fetch_command)
    env = os.environ.get(spec.env_var)
    if env:
        p = Path(env).expanduser()
        if p.is_file():
            return p
        raise MissingWeightsError(name, [_not_a_file(p, f"from ${spec.env_var}", spec)], spec.fetch_command)
    tried = [f"${spec.env_var} (not set)"]
    if name == "clip-bpe-vocab" and not _bundled(name):
        tried.append("the copy inside the open_clip package (open-clip-torch not installed)")
    for p in [*_bundled(name), *_cached(spec)]:
        if p.is_file():
            check_sidecar(p)
            return p
        tried.append(f"{p} ({'bundled copy' if p not in _cached(spec) else 'cache'})")
    raise MissingWeightsError(name, tried, spec.fetch_command, spec.env_var)


def resolve_backbone_weights(name: str, explicit: str | os.PathLike | None = None, download: bool = False) -> Path:
    """A backbone's weight file, trying each official file it accepts (viclip-l: .pth, then -hf).

    ``download=True`` fetches the first of them into the cache when none is found (instead of failing).
    """
    names = BACKBONE_WEIGHTS.get(name, (name,))
    if explicit:
        return resolve_weights(names[0], explicit)
    try:
        return _resolve_any(name, names)
    except MissingWeightsError as e:
        if not download or _points_nowhere(e.tried):
            raise  # an explicit env var pointing nowhere is not replaced by a download
        return fetch_weights(names[0])


def _resolve_any(name: str, names: tuple[str, ...]) -> Path:
    tried: list[str] = []
    for n in names:
        try:
            return resolve_weights(n)
        except MissingWeightsError as e:
            if len(e.tried) == 1 and _points_nowhere(e.tried):
                raise  # an environment variable pointing nowhere is an error, not a reason to look elsewhere
            tried += e.tried
    first = weight_spec(names[0])
    raise MissingWeightsError(name, tried, first.fetch_command, first.env_var)




def _sidecar(path: Path) -> Path:
    return path.with_name(path.name + ".json")


def check_sidecar(path: Path) -> None:
    """Refuse a cached file whose size differs from the one recorded when it was fetched."""
    side = _sidecar(path)
    if side.is_file():
        rec = json.loads(side.read_text())
        if rec.get("size") is not None and path.stat().st_size != rec["size"]:
            raise WeightsVerificationError(
                f"{path} is {path.stat().st_size} bytes but was {rec['size']} when fetched (truncated or replaced?); "
                f"delete it and run the fetch command again")


def verify_file(path: Path, spec: WeightSpec) -> dict[str, Any]:
    """Check size/sha256 against the spec (exact where known, approximate size warns); return what was measured."""
    size = path.stat().st_size
    if spec.size is not None and size != spec.size:
        raise WeightsVerificationError(f"{path}: {size} bytes, expected {spec.size} for {spec.name}")
    digest = sha256_file(path, 1 << 22)
    if spec.sha256 is not None and digest != spec.sha256.lower():
        raise WeightsVerificationError(f"{path}: sha256 {digest}, expected {spec.sha256} for {spec.name}")
    if spec.approx_size and abs(size - spec.approx_size) > APPROX_TOLERANCE * spec.approx_size:
        warnings.warn(f"{path}: {size / 1e6:.1f} MB, expected about {spec.approx_size / 1e6:.1f} MB for {spec.name}",
                      stacklevel=2)
    return {"name": spec.name, "size": size, "sha256": digest, "source": spec.source,
            "fetched_at": time.strftime("%Y-%m-%dT%H:%M:%S%z")}


def _clip_hub_repo(name: str) -> str:
    model, tag = parse_clip_name(name)
    from vlm.backbones.openclip import import_open_clip

    cfg = import_open_clip().get_pretrained_cfg(model, tag)
    repo = (cfg or {}).get("hf_hub", "").strip("/")
    if not repo:
        raise ValueError(f"open_clip knows no Hugging Face hub repository for {model} / {tag}")
    return repo


def _download_url(url: str, dest: Path) -> None:
    """Stream ``url`` to ``dest`` through a ``.part`` file, with a tqdm progress bar."""
    from tqdm.auto import tqdm

    part = dest.with_name(dest.name + ".part")
    with urllib.request.urlopen(url) as resp, open(part, "wb") as out:  # noqa: S310 (fixed https/http URLs)
        total = int(resp.headers.get("Content-Length") or 0) or None
        with tqdm(total=total, unit="B", unit_scale=True, desc=dest.name) as bar:
            while block := resp.read(1 << 20):
                out.write(block)
                bar.update(len(block))
    part.replace(dest)


def _hub_download(repo_id: str, filename: str, revision: str | None, folder: Path) -> Path:
    try:
        from huggingface_hub import hf_hub_download
    except ImportError as e:
        raise ImportError("fetching from the Hugging Face hub needs huggingface_hub: "
                          "pip install huggingface_hub") from e
    return Path(hf_hub_download(repo_id=repo_id, filename=filename, revision=revision, local_dir=str(folder)))


def fetch_weights(name: str, *, force: bool = False) -> Path:
    """Download ``name`` into the cache (hub or URL, with progress), verify it and record a sidecar."""
    spec = weight_spec(name)
    folder = spec.cache_folder
    folder.mkdir(parents=True, exist_ok=True)
    if not force:
        for p in _cached(spec):
            if p.is_file():
                check_sidecar(p)
                return p
    if spec.url:
        dest = spec.cache_path
        _download_url(spec.url, dest)
    else:
        repo = spec.repo_id or _clip_hub_repo(name)
        dest = None
        errors = []
        for filename in (spec.filename, *spec.alt_filenames):
            try:
                got = _hub_download(repo, filename, spec.revision, folder)
            except ImportError:
                raise
            except Exception as e:  # the hub's not-found errors differ between huggingface_hub versions
                errors.append(f"{filename}: {e}")
                continue
            dest = folder / filename
            if got.resolve() != dest.resolve():
                shutil.copyfile(got, dest)
            break
        if dest is None:
            raise RuntimeError(f"could not download {name} from hf://{repo}:\n  " + "\n  ".join(errors))
    try:
        record = verify_file(dest, spec)
    except WeightsVerificationError:
        dest.unlink(missing_ok=True)
        raise
    _sidecar(dest).write_text(json.dumps(record, indent=2))
    return dest


# ---------------------------------------------------------------------------------------------- CLI


def weights_table() -> list[dict[str, str]]:
    """One row per known weight file: name, status (path or missing), env var, source, description."""
    rows = []
    for spec in KNOWN_WEIGHTS.values():
        try:
            status = str(resolve_weights(spec.name))
        except (MissingWeightsError, WeightsVerificationError) as e:
            status = "missing" if isinstance(e, MissingWeightsError) else f"invalid: {e}"
        rows.append({"name": spec.name, "status": status, "env_var": spec.env_var, "source": spec.source,
                     "description": spec.description})
    return rows


def cmd_list() -> int:
    """Print the weights table (``harness weights list``)."""
    rows = weights_table()
    width = max(len(r["name"]) for r in rows)
    print(f"cache: {weights_dir()}  (set ${CACHE_ENV} to move it)")
    for r in rows:
        print(f"{r['name']:<{width}}  {r['status']}\n{'':<{width}}  ${r['env_var']}  {r['source']}  {r['description']}")
    return 0


def one_line(err: BaseException) -> str:
    """An error message on one line: `MissingWeightsError` lists the paths it tried on lines of their own."""
    lines = [" ".join(ln.split()) for ln in str(err).splitlines() if ln.strip()]
    text = lines[0] if lines else type(err).__name__
    for ln in lines[1:]:
        item = ln.startswith("- ")
        text += (" " if text.endswith(":") else "; " if item else ". ") + ln.removeprefix("- ")
    return text


def cmd_path(name: str, explicit: str | None = None) -> int:
    """Print the resolved path of ``name`` (``harness weights path NAME``); exit 2 with a one-line error if missing."""
    try:
        print(resolve_backbone_weights(name, explicit))  # viclip-l: either official file
        return 0
    except (MissingWeightsError, WeightsVerificationError, UnknownNameError, ValueError) as e:
        print(f"harness weights path: error: {one_line(e)}", file=sys.stderr)
        return 2


def cmd_fetch(name: str, force: bool = False) -> int:
    """Download ``name`` into the cache (``harness weights fetch NAME``) and print where it went; 2 on failure."""
    try:
        print(fetch_weights(name, force=force))
        return 0
    except (WeightsVerificationError, UnknownNameError, ImportError, RuntimeError, ValueError, OSError) as e:
        print(f"harness weights fetch: error: fetch {name} failed: {one_line(e)}", file=sys.stderr)
        return 2


def run_weights_cli(args: argparse.Namespace) -> int:
    """Dispatch a parsed ``harness weights ...`` command."""
    if args.weights_command == "list":
        return cmd_list()
    if args.weights_command == "path":
        return cmd_path(args.name, getattr(args, "weights", None))
    return cmd_fetch(args.name, force=args.force)


def add_weights_cli(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``weights list|path NAME|fetch NAME`` to argparse subparsers; ``args.handler(args)`` runs it."""
    p = subparsers.add_parser("weights", help="list, locate or download backbone weights")
    sub = p.add_subparsers(dest="weights_command", required=True, metavar="{list,path,fetch}")
    sub.add_parser("list", help="known weight files and where they are")
    pp = sub.add_parser("path", help="print the file a name resolves to")
    pp.add_argument("name")
    pp.add_argument("--weights", default=None, help="an explicit path to check instead of the env var and cache")
    pf = sub.add_parser("fetch", help="download into the cache and verify")
    pf.add_argument("name")
    pf.add_argument("--force", action="store_true", help="download again even if cached")
    p.set_defaults(func=run_weights_cli, handler=run_weights_cli)  # harness/cli.py dispatches on ``handler``
    return p
