"""The table of data files the tasks need (`ASSETS`, e.g. HumanoidBench's H1 ankle mesh), on `core.fetch`.

Each asset has its source URL, sha256, size and licence. One small enough to ship (``shipped=True``) is package data
of ``core`` at ``core/data/<name>``, beside its LICENSE and NOTICE, so a fresh clone or install needs no network and
no folder beside the checkout. `resolve_asset` looks (through `core.fetch.FileTable.locate`) at an explicit path (a
config field), ``$MVR_HARNESS_ASSETS/<name>`` (a user's override folder), the shipped copy, then the cache
``$MVR_HARNESS_CACHE/assets/<name>``; every file found is checked against the table's sha256 (once per file version)
and a wrong one is refused. A missing asset raises `MissingAssetError`, naming every place looked and the
``harness assets fetch NAME`` command; `fetch_asset` downloads one into the cache (sha256 checked, nothing left
behind on failure).
"""

from __future__ import annotations

import os
from pathlib import Path

from core.fetch import CACHE_ENV, FetchError, FileSpec, FileTable, MissingFileError

__all__ = ["ASSETS", "ASSETS_ENV", "ASSET_FILES", "AssetError", "CACHE_ENV", "H1_ANKLE_MESH", "HUMANOIDBENCH_COMMIT",
           "MissingAssetError", "PACKAGE_DATA", "asset_file", "asset_spec", "fetch_asset", "locate_asset",
           "resolve_asset"]

ASSETS_ENV = "MVR_HARNESS_ASSETS"
PACKAGE_DATA = Path(__file__).resolve().parent / "data"
"""Where shipped assets live (package data of ``core``, listed in pyproject's ``[tool.setuptools.package-data]``)."""


def asset_file(name: str, url: str, sha256: str, size: int, licence: str, description: str, *,
               shipped: bool = False) -> FileSpec:
    """The table entry of an asset: ``name`` is its path relative to the assets folder (``humanoidbench/x.stl``)."""
    folder, _, filename = name.rpartition("/")
    return FileSpec(kind="assets", name=name, folder=folder, filename=filename, url=url, sha256=sha256, size=size,
                    licence=licence, description=description, shipped=shipped)


HUMANOIDBENCH_COMMIT = "791405f5eacf879adbc99105adb3fee73f5a49fc"
H1_ANKLE_MESH = "humanoidbench/h1_ankle_link.stl"

ASSETS: dict[str, FileSpec] = {
    H1_ANKLE_MESH: asset_file(
        H1_ANKLE_MESH,
        ("https://raw.githubusercontent.com/carlosferrazza/humanoid-bench/"
         f"{HUMANOIDBENCH_COMMIT}/humanoid_bench/assets/h1/assets/left_ankle_link.stl"),
        "4af30aca229a4465b2249d298ebd67d5859a2eeade8c2015035e9c0deb06a33a",
        439_484,
        "BSD-3-Clause (Unitree H1 model)",
        "HumanoidBench's h1_pos ankle-link mesh (both ankles, visual and collision)",
        shipped=True,
    ),
}
"""Known assets by name."""


class AssetError(FetchError):
    """An asset that cannot be used (unknown name, wrong hash, failed download)."""


class MissingAssetError(MissingFileError, AssetError):
    """No asset file in any place looked; the message names each place and the fetch command."""


def asset_spec(name: str) -> FileSpec:
    """The table entry of ``name``; an unknown name lists the known ones."""
    try:
        return ASSETS[name]
    except KeyError:
        raise AssetError(f"unknown asset {name!r}; known: {', '.join(sorted(ASSETS))}") from None


def _shipped_copy(spec: FileSpec) -> Path | None:
    """The shipped copy's path (`PACKAGE_DATA` read at call time, so tests can move it), or None."""
    return PACKAGE_DATA / spec.name if spec.shipped else None


ASSET_FILES = FileTable(
    kind="assets", noun="asset", title="data files the tasks need (meshes)", subject="asset {name!r}",
    entries=ASSETS, lookup=asset_spec, error=AssetError, missing=MissingAssetError, explicit_flag="--path",
    folder_env=ASSETS_ENV, shipped_where="package data", shipped_copy=_shipped_copy,
    nowhere="{where} for asset {name!r} is not a file: {path}",
)
"""The assets as a `core.fetch.FileTable`: what ``harness assets`` lists, locates and fetches."""


def locate_asset(name: str, explicit: str | os.PathLike | None = None) -> tuple[str, Path]:
    """(where, checked path) of asset ``name``, as `resolve_asset` finds it (``harness doctor`` names the place)."""
    return ASSET_FILES.locate(name, explicit)


def resolve_asset(name: str, explicit: str | os.PathLike | None = None) -> Path:
    """The checked file of asset ``name``: explicit path, ``$MVR_HARNESS_ASSETS/<name>``, the shipped copy, the cache.

    An explicit path that is not a file is an error at once (no silent fallback).
    """
    return ASSET_FILES.resolve(name, explicit)


def fetch_asset(name: str, url: str | None = None, progress: bool = True, force: bool = False) -> Path:
    """Download asset ``name`` (from ``url`` or its table URL) into the cache, sha256 checked; its path.

    A valid cached copy is kept unless ``url`` or ``force`` is given.
    """
    return ASSET_FILES.fetch(name, url=url, force=force, progress=progress)
