"""core.assets: resolution order, the shipped copy (package data), the missing-asset message, sha256 checks, download
and ``harness assets``."""

from __future__ import annotations

import fnmatch
import hashlib
import http.server
import threading
import tomllib
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import pytest

import core.assets as assets
from core.assets import AssetError, AssetSpec, MissingAssetError, fetch_asset, locate_asset, resolve_asset
from harness.cli import main

NAME = "test/blob.bin"
DATA = b"mvr-harness asset test\n" * 100
ROOT = Path(__file__).resolve().parents[1]
MESH = "humanoidbench/h1_ankle_link.stl"


@pytest.fixture
def blob(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> AssetSpec:
    """A known asset ``test/blob.bin`` with DATA's hash, an empty cache and no assets folder."""
    spec = AssetSpec(NAME, "http://127.0.0.1:9/unused", hashlib.sha256(DATA).hexdigest(), len(DATA), "none", "test")
    monkeypatch.setitem(assets.ASSETS, NAME, spec)
    monkeypatch.setenv(assets.CACHE_ENV, str(tmp_path / "cache"))
    monkeypatch.delenv(assets.ASSETS_ENV, raising=False)
    return spec


@pytest.fixture
def shipped(blob: AssetSpec, monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> AssetSpec:
    """``blob`` as a shipped asset whose package-data folder is ``tmp_path/pkg`` (holding DATA)."""
    spec = replace(blob, shipped=True)
    monkeypatch.setitem(assets.ASSETS, NAME, spec)
    monkeypatch.setattr(assets, "PACKAGE_DATA", tmp_path / "pkg")
    (tmp_path / "pkg" / "test").mkdir(parents=True)
    (tmp_path / "pkg" / NAME).write_bytes(DATA)
    return spec


@pytest.fixture
def server(tmp_path: Path) -> Iterator[str]:
    """A local HTTP server on 127.0.0.1 serving ``good.bin`` (DATA) and ``bad.bin`` (other bytes)."""
    root = tmp_path / "www"
    root.mkdir()
    (root / "good.bin").write_bytes(DATA)
    (root / "bad.bin").write_bytes(DATA[:-1] + b"X")

    class Handler(http.server.SimpleHTTPRequestHandler):
        def __init__(self, *a, **kw):
            super().__init__(*a, directory=str(root), **kw)

        def log_message(self, *_):
            pass

    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{httpd.server_address[1]}"
    finally:
        httpd.shutdown()
        httpd.server_close()


def _leftovers(spec: AssetSpec) -> list[Path]:
    folder = spec.cache_path().parent
    return sorted(folder.iterdir()) if folder.is_dir() else []


def test_fetch_from_local_server(blob: AssetSpec, server: str) -> None:
    path = fetch_asset(NAME, url=f"{server}/good.bin", progress=False)
    assert path == blob.cache_path() and path.read_bytes() == DATA
    assert _leftovers(blob) == [path]  # no temporary file left
    assert resolve_asset(NAME) == path


def test_wrong_hash_download_refused_and_nothing_left(blob: AssetSpec, server: str) -> None:
    with pytest.raises(AssetError, match="sha256.*nothing was saved"):
        fetch_asset(NAME, url=f"{server}/bad.bin", progress=False)
    assert _leftovers(blob) == []
    with pytest.raises(AssetError, match="failed"):  # a missing file on the server: an HTTP error, nothing left
        fetch_asset(NAME, url=f"{server}/absent.bin", progress=False)
    assert _leftovers(blob) == []


def test_fetch_file_url(blob: AssetSpec, tmp_path: Path) -> None:
    src = tmp_path / "src.bin"
    src.write_bytes(DATA)
    assert fetch_asset(NAME, url=src.as_uri(), progress=False).read_bytes() == DATA


def test_resolution_order(blob: AssetSpec, monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    cached = blob.cache_path()
    cached.parent.mkdir(parents=True)
    cached.write_bytes(DATA)
    assert resolve_asset(NAME) == cached
    folder = tmp_path / "assets"
    (folder / "test").mkdir(parents=True)
    (folder / NAME).write_bytes(DATA)
    monkeypatch.setenv(assets.ASSETS_ENV, str(folder))
    assert resolve_asset(NAME) == folder / NAME  # the variable before the cache
    explicit = tmp_path / "mine.bin"
    explicit.write_bytes(DATA)
    assert resolve_asset(NAME, explicit) == explicit  # an explicit path before both
    with pytest.raises(AssetError, match="not a file"):  # an explicit path to nothing: no silent fallback
        resolve_asset(NAME, tmp_path / "nothing.bin")
    monkeypatch.setenv(assets.ASSETS_ENV, str(tmp_path / "empty"))
    assert resolve_asset(NAME) == cached  # a variable without the file falls through to the cache


def test_wrong_hash_file_refused(blob: AssetSpec, tmp_path: Path) -> None:
    bad = tmp_path / "bad.bin"
    bad.write_bytes(b"not it")
    with pytest.raises(AssetError, match=f"{bad}.*sha256"):
        resolve_asset(NAME, bad)


def test_missing_message_names_places_and_fetch_command(blob: AssetSpec, monkeypatch: pytest.MonkeyPatch,
                                                        tmp_path: Path) -> None:
    monkeypatch.setenv(assets.ASSETS_ENV, str(tmp_path / "assets"))
    with pytest.raises(MissingAssetError) as info:
        resolve_asset(NAME)
    text = str(info.value)
    assert "\n" not in text and f"harness assets fetch {NAME}" in text
    assert str(tmp_path / "assets" / NAME) in text and str(blob.cache_path()) in text


def test_table_entry_of_the_ankle_mesh() -> None:
    spec = assets.ASSETS["humanoidbench/h1_ankle_link.stl"]
    assert spec.url == ("https://raw.githubusercontent.com/carlosferrazza/humanoid-bench/"
                        "791405f5eacf879adbc99105adb3fee73f5a49fc/humanoid_bench/assets/h1/assets/left_ankle_link.stl")
    assert spec.sha256 == "4af30aca229a4465b2249d298ebd67d5859a2eeade8c2015035e9c0deb06a33a"
    assert spec.size == 439_484 and spec.shipped


def test_cli_fetch_path_list(blob: AssetSpec, server: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["assets", "path", NAME]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"harness assets fetch {NAME}" in err
    assert main(["assets", "fetch", NAME, "--url", f"{server}/bad.bin"]) == 2
    assert "sha256" in capsys.readouterr().err and _leftovers(blob) == []
    assert main(["assets", "fetch", NAME, "--url", f"{server}/good.bin"]) == 0
    capsys.readouterr()
    assert main(["assets", "path", NAME]) == 0
    assert capsys.readouterr().out.strip() == str(blob.cache_path())
    assert main(["assets", "list"]) == 0
    assert str(blob.cache_path()) in capsys.readouterr().out


# ------------------------------------------------------------------------ the shipped copy (package data)


def test_ankle_mesh_ships_and_resolves_offline(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.delenv(assets.ASSETS_ENV, raising=False)
    monkeypatch.setenv(assets.CACHE_ENV, str(tmp_path / "empty-cache"))
    where, path = locate_asset(MESH)
    assert where == "package data" and path == ROOT / "core" / "data" / MESH
    assert assets.sha256_file(path) == assets.ASSETS[MESH].sha256 and path.stat().st_size == assets.ASSETS[MESH].size
    folder = path.parent
    assert "Redistribution and use in source and binary forms" in (folder / "LICENSE").read_text()
    notice = (folder / "NOTICE").read_text()
    assert assets.HUMANOIDBENCH_COMMIT in notice and "carlosferrazza/humanoid-bench" in notice
    assert assets.ASSETS[MESH].sha256 in notice
    assert not (tmp_path / "empty-cache").exists()  # nothing fetched, nothing written


def test_package_data_config_covers_every_shipped_file() -> None:
    """pyproject's package-data globs match each shipped asset and its LICENSE/NOTICE (else a wheel lacks them)."""
    patterns = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]["core"]
    shipped = [spec for spec in assets.ASSETS.values() if spec.shipped]
    assert shipped
    for spec in shipped:
        for rel in (spec.name, str(Path(spec.name).parent / "LICENSE"), str(Path(spec.name).parent / "NOTICE")):
            assert (ROOT / "core" / "data" / rel).is_file(), rel
            assert any(fnmatch.fnmatch(f"data/{rel}", p) for p in patterns), (rel, patterns)


def test_shipped_copy_order(shipped: AssetSpec, monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    packaged = tmp_path / "pkg" / NAME
    cached = shipped.cache_path()
    cached.parent.mkdir(parents=True)
    cached.write_bytes(DATA)
    assert locate_asset(NAME) == ("package data", packaged)  # before the cache
    folder = tmp_path / "override"
    (folder / "test").mkdir(parents=True)
    (folder / NAME).write_bytes(DATA)
    monkeypatch.setenv(assets.ASSETS_ENV, str(folder))
    assert locate_asset(NAME) == (f"${assets.ASSETS_ENV}", folder / NAME)  # the user's override first
    monkeypatch.delenv(assets.ASSETS_ENV)
    packaged.unlink()
    assert locate_asset(NAME) == ("cache", cached)  # a fetched copy still serves when the shipped one is gone


def test_damaged_shipped_copy_refused(shipped: AssetSpec, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "pkg" / NAME).write_bytes(DATA[:-1] + b"!")
    with pytest.raises(AssetError, match="sha256"):
        resolve_asset(NAME)
    assert main(["assets", "path", NAME]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(tmp_path / "pkg" / NAME) in err and "sha256" in err


def test_missing_shipped_copy_says_broken_install(shipped: AssetSpec, tmp_path: Path) -> None:
    (tmp_path / "pkg" / NAME).unlink()
    with pytest.raises(MissingAssetError) as info:
        resolve_asset(NAME)
    text = str(info.value)
    assert "\n" not in text and "broken install" in text and f"package data {tmp_path / 'pkg' / NAME}" in text
    assert f"harness assets fetch {NAME}" in text


def test_fetch_of_a_shipped_asset_downloads_nothing(shipped: AssetSpec, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["assets", "fetch", NAME]) == 0  # the table URL is unreachable: nothing may be downloaded
    assert "already present" in capsys.readouterr().out and _leftovers(shipped) == []
