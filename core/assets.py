"""Data files the tasks need (e.g. HumanoidBench's H1 ankle mesh): shipped ones and downloadable ones.

A table of known assets (`ASSETS`), each with its source URL, sha256 and size. An asset small enough to ship
(``shipped=True``) is package data of ``core`` at ``core/data/<name>``, beside its LICENSE and NOTICE, so a
fresh clone or install needs no network and no folder beside the checkout. `resolve_asset` finds one in this
order: an explicit path (a config field), ``$MVR_HARNESS_ASSETS/<name>`` (a user's override folder), the
shipped copy, the cache ``$MVR_HARNESS_CACHE/assets/<name>`` (default ``~/.cache/mvr-harness``, the same root
as the backbone weights' cache). Every file found is checked against the table's sha256 (once per file
version) and a wrong one is refused; a missing asset raises `MissingAssetError`, naming every place looked
and the ``harness assets fetch NAME`` command. `fetch_asset` (for assets too big to ship) downloads to a
temporary file in the cache folder, checks the sha256 and renames it into place, so a bad download leaves
nothing behind.
"""

from __future__ import annotations

import hashlib
import os
import sys
import tempfile
import urllib.request
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

CACHE_ENV = "MVR_HARNESS_CACHE"
ASSETS_ENV = "MVR_HARNESS_ASSETS"
PACKAGE_DATA = Path(__file__).resolve().parent / "data"
"""Where shipped assets live (package data of ``core``, listed in pyproject's ``[tool.setuptools.package-data]``)."""


def cache_root() -> Path:
    """The harness cache root: ``$MVR_HARNESS_CACHE`` or ``~/.cache/mvr-harness``."""
    env = os.environ.get(CACHE_ENV)
    return Path(env).expanduser() if env else Path.home() / ".cache" / "mvr-harness"


@dataclass(frozen=True)
class AssetSpec:
    """One asset file: its name (a relative path), source URL, sha256, size, licence, and whether it ships."""

    name: str
    url: str
    sha256: str
    size: int
    licence: str
    description: str
    shipped: bool = False
    """True: a copy ships as package data at ``core/data/<name>`` (with LICENSE and NOTICE beside it)."""

    @property
    def fetch_command(self) -> str:
        return f"harness assets fetch {self.name}"

    def cache_path(self) -> Path:
        return cache_root() / "assets" / self.name

    def package_path(self) -> Path | None:
        """The shipped copy's path (read at call time, so tests can move `PACKAGE_DATA`), or None."""
        return PACKAGE_DATA / self.name if self.shipped else None


HUMANOIDBENCH_COMMIT = "791405f5eacf879adbc99105adb3fee73f5a49fc"
H1_ANKLE_MESH = "humanoidbench/h1_ankle_link.stl"

ASSETS: dict[str, AssetSpec] = {
    H1_ANKLE_MESH: AssetSpec(
        name=H1_ANKLE_MESH,
        url=("https://raw.githubusercontent.com/carlosferrazza/humanoid-bench/"
             f"{HUMANOIDBENCH_COMMIT}/humanoid_bench/assets/h1/assets/left_ankle_link.stl"),
        sha256="4af30aca229a4465b2249d298ebd67d5859a2eeade8c2015035e9c0deb06a33a",
        size=439_484,
        licence="BSD-3-Clause (Unitree H1 model)",
        description="HumanoidBench's h1_pos ankle-link mesh (both ankles, visual and collision)",
        shipped=True,
    ),
}
"""Known assets by name."""


class AssetError(RuntimeError):
    """An asset that cannot be used (unknown name, wrong hash, failed download)."""


class MissingAssetError(AssetError):
    """No asset file in any place looked; the message names each place and the fetch command."""

    def __init__(self, name: str, tried: list[str], fetch_command: str, shipped: bool = False) -> None:
        self.name, self.tried, self.fetch_command = name, tried, fetch_command
        hint = ("Its shipped copy is missing (a broken install: reinstall mvr-harness), or download it with: "
                if shipped else "Download it with: ")
        super().__init__(f"asset {name!r} not found (looked in: {'; '.join(tried)}). {hint}{fetch_command}  "
                         f"(or set ${ASSETS_ENV} to a folder holding {name})")


def asset_spec(name: str) -> AssetSpec:
    """The table entry of ``name``; an unknown name lists the known ones."""
    try:
        return ASSETS[name]
    except KeyError:
        raise AssetError(f"unknown asset {name!r}; known: {', '.join(sorted(ASSETS))}") from None


def sha256_file(path: Path, chunk: int = 1 << 20) -> str:
    """Hex sha256 of a file, read in blocks (assets, weights and checkpoint files all use this one)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(chunk):
            h.update(block)
    return h.hexdigest()


@lru_cache(maxsize=64)
def _verified(path: str, size: int, mtime_ns: int, sha256: str) -> bool:
    return sha256_file(Path(path)) == sha256


def check_asset_file(spec: AssetSpec, path: Path) -> Path:
    """``path`` if it holds ``spec``'s exact bytes (sha256), else `AssetError` naming it."""
    st = path.stat()
    if not _verified(str(path.resolve()), st.st_size, st.st_mtime_ns, spec.sha256):
        raise AssetError(f"{path} is not asset {spec.name!r}: sha256 {sha256_file(path)} != {spec.sha256} "
                         f"(replace it, or re-download with: {spec.fetch_command})")
    return path


def asset_candidates(name: str, explicit: str | os.PathLike | None = None) -> list[tuple[str, Path]]:
    """(where, path) of every place `resolve_asset` looks, in order."""
    spec = asset_spec(name)
    out: list[tuple[str, Path]] = []
    if explicit:
        out.append(("explicit path", Path(explicit).expanduser()))
    env = os.environ.get(ASSETS_ENV)
    if env:
        out.append((f"${ASSETS_ENV}", Path(env).expanduser() / name))
    packaged = spec.package_path()
    if packaged is not None:
        out.append(("package data", packaged))
    out.append(("cache", spec.cache_path()))
    return out


def locate_asset(name: str, explicit: str | os.PathLike | None = None) -> tuple[str, Path]:
    """(where, checked path) of asset ``name``, as `resolve_asset` finds it (``harness doctor`` names the place)."""
    spec = asset_spec(name)
    tried = []
    for where, path in asset_candidates(name, explicit):
        if path.is_file():
            return where, check_asset_file(spec, path)
        if where == "explicit path":
            raise AssetError(f"explicit path for asset {name!r} is not a file: {path}")
        tried.append(f"{where} {path}")
    raise MissingAssetError(name, tried, spec.fetch_command, spec.shipped)


def resolve_asset(name: str, explicit: str | os.PathLike | None = None) -> Path:
    """The checked file of asset ``name``: explicit path, ``$MVR_HARNESS_ASSETS/<name>``, the shipped copy, the cache.

    An explicit path that is not a file is an error at once (no silent fallback).
    """
    return locate_asset(name, explicit)[1]


def fetch_asset(name: str, url: str | None = None, progress: bool = True) -> Path:
    """Download asset ``name`` (from ``url`` or its table URL) into the cache, sha256 checked; its path.

    The bytes go to a temporary file beside the destination and are renamed into place only after the hash
    matches: a failed or wrong download leaves nothing behind.
    """
    spec = asset_spec(name)
    dest = spec.cache_path()
    dest.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(dir=dest.parent, prefix=f".{dest.name}.", suffix=".part")
    tmp = Path(tmp_name)
    try:
        h = hashlib.sha256()
        try:
            with os.fdopen(fd, "wb") as out, urllib.request.urlopen(url or spec.url) as resp:  # noqa: S310
                total = int(resp.headers.get("Content-Length") or 0) or spec.size
                bar = _progress_bar(total, dest.name) if progress else None
                while block := resp.read(1 << 16):
                    out.write(block)
                    h.update(block)
                    if bar is not None:
                        bar.update(len(block))
                if bar is not None:
                    bar.close()
        except (OSError, ValueError) as err:  # no network, a bad or malformed URL, a full disk
            raise AssetError(f"download of {name!r} from {url or spec.url} failed: {err}; nothing was saved") from err
        if h.hexdigest() != spec.sha256:
            raise AssetError(f"download of {name!r} from {url or spec.url} has sha256 {h.hexdigest()}, expected "
                             f"{spec.sha256}; nothing was saved")
        os.chmod(tmp, 0o644)
        os.replace(tmp, dest)
    finally:
        if tmp.exists():
            tmp.unlink()
    return dest


class _PlainBar:
    """A minimal progress line on stderr where tqdm is not installed."""

    def __init__(self, total: int, desc: str) -> None:
        self.total, self.desc, self.n = total, desc, 0

    def update(self, n: int) -> None:
        self.n += n
        pct = 100.0 * self.n / self.total if self.total else 0.0
        print(f"\r{self.desc}: {self.n}/{self.total} bytes ({pct:.0f}%)", end="", file=sys.stderr, flush=True)

    def close(self) -> None:
        print(file=sys.stderr)


def _progress_bar(total: int, desc: str):  # noqa: ANN202 (tqdm or the plain bar)
    try:
        from tqdm.auto import tqdm
    except ImportError:
        return _PlainBar(total, desc)
    return tqdm(total=total, unit="B", unit_scale=True, desc=desc)

