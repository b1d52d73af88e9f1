"""core.assets: resolution order, the shipped copy (package data), the missing-asset message, sha256 checks, download
and ``harness assets``; and that assets and weights are one fetch system (`core.fetch`)."""

from __future__ import annotations

import argparse
import fnmatch
import hashlib
import http.server
import re
import shutil
import threading
import tomllib
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import pytest

import core.assets as assets
from core.assets import AssetError, MissingAssetError, asset_file, fetch_asset, locate_asset, resolve_asset
from core.fetch import FileSpec, FileTable, MissingFileError, sha256_file
from harness.cli import main
from harness.files_cli import add_file_commands, run_files_cli
from vlm.backbones.weights import KNOWN_WEIGHTS, WEIGHT_FILES, MissingWeightsError, weight_spec

NAME = "test/blob.bin"
DATA = b"mvr-harness asset test\n" * 100
ROOT = Path(__file__).resolve().parents[2]
MESH = "humanoidbench/h1_ankle_link.stl"


@pytest.fixture
def blob(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> FileSpec:
    """A known asset ``test/blob.bin`` with DATA's hash, an empty cache and no assets folder."""
    spec = asset_file(NAME, "http://127.0.0.1:9/unused", hashlib.sha256(DATA).hexdigest(), len(DATA), "none", "test")
    monkeypatch.setitem(assets.ASSETS, NAME, spec)
    monkeypatch.setenv(assets.CACHE_ENV, str(tmp_path / "cache"))
    monkeypatch.delenv(assets.ASSETS_ENV, raising=False)
    return spec


@pytest.fixture
def shipped(blob: FileSpec, monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> FileSpec:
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


def _leftovers(spec: FileSpec) -> list[Path]:
    folder = spec.cache_path.parent
    return sorted(folder.iterdir()) if folder.is_dir() else []


def test_fetch_from_local_server(blob: FileSpec, server: str) -> None:
    path = fetch_asset(NAME, url=f"{server}/good.bin", progress=False)
    assert path == blob.cache_path and path.read_bytes() == DATA
    assert _leftovers(blob) == [path]  # no temporary file left
    assert resolve_asset(NAME) == path


def test_wrong_hash_download_refused_and_nothing_left(blob: FileSpec, server: str) -> None:
    with pytest.raises(AssetError, match="sha256.*nothing was saved"):
        fetch_asset(NAME, url=f"{server}/bad.bin", progress=False)
    assert _leftovers(blob) == []
    with pytest.raises(AssetError, match="failed"):  # a missing file on the server: an HTTP error, nothing left
        fetch_asset(NAME, url=f"{server}/absent.bin", progress=False)
    assert _leftovers(blob) == []


def test_fetch_file_url(blob: FileSpec, tmp_path: Path) -> None:
    src = tmp_path / "src.bin"
    src.write_bytes(DATA)
    assert fetch_asset(NAME, url=src.as_uri(), progress=False).read_bytes() == DATA


def test_resolution_order(blob: FileSpec, monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    cached = blob.cache_path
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


def test_wrong_hash_file_refused(blob: FileSpec, tmp_path: Path) -> None:
    bad = tmp_path / "bad.bin"
    bad.write_bytes(b"not it")
    with pytest.raises(AssetError, match=f"{bad}.*sha256"):
        resolve_asset(NAME, bad)


def test_missing_message_names_places_and_fetch_command(blob: FileSpec, monkeypatch: pytest.MonkeyPatch,
                                                        tmp_path: Path) -> None:
    monkeypatch.setenv(assets.ASSETS_ENV, str(tmp_path / "assets"))
    with pytest.raises(MissingAssetError) as info:
        resolve_asset(NAME)
    text = str(info.value)
    assert "\n" not in text and f"harness assets fetch {NAME}" in text
    assert str(tmp_path / "assets" / NAME) in text and str(blob.cache_path) in text


def test_table_entry_of_the_ankle_mesh() -> None:
    spec = assets.ASSETS["humanoidbench/h1_ankle_link.stl"]
    assert spec.url == ("https://raw.githubusercontent.com/carlosferrazza/humanoid-bench/"
                        "791405f5eacf879adbc99105adb3fee73f5a49fc/humanoid_bench/assets/h1/assets/left_ankle_link.stl")
    assert spec.sha256 == "4af30aca229a4465b2249d298ebd67d5859a2eeade8c2015035e9c0deb06a33a"
    assert spec.size == 439_484 and spec.shipped


def test_cli_fetch_path_list(blob: FileSpec, server: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["assets", "path", NAME]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"harness assets fetch {NAME}" in err
    assert main(["assets", "fetch", NAME, "--url", f"{server}/bad.bin"]) == 2
    assert "sha256" in capsys.readouterr().err and _leftovers(blob) == []
    assert main(["assets", "fetch", NAME, "--url", f"{server}/good.bin"]) == 0
    capsys.readouterr()
    assert main(["assets", "path", NAME]) == 0
    assert capsys.readouterr().out.strip() == str(blob.cache_path)
    assert main(["assets", "list"]) == 0
    assert str(blob.cache_path) in capsys.readouterr().out


# ------------------------------------------------------------------------ the shipped copy (package data)


def test_ankle_mesh_ships_and_resolves_offline(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.delenv(assets.ASSETS_ENV, raising=False)
    monkeypatch.setenv(assets.CACHE_ENV, str(tmp_path / "empty-cache"))
    where, path = locate_asset(MESH)
    assert where == "package data" and path == ROOT / "core" / "data" / MESH
    assert sha256_file(path) == assets.ASSETS[MESH].sha256 and path.stat().st_size == assets.ASSETS[MESH].size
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


def test_shipped_copy_order(shipped: FileSpec, monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    packaged = tmp_path / "pkg" / NAME
    cached = shipped.cache_path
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


def test_damaged_shipped_copy_refused(shipped: FileSpec, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "pkg" / NAME).write_bytes(DATA[:-1] + b"!")
    with pytest.raises(AssetError, match="sha256"):
        resolve_asset(NAME)
    assert main(["assets", "path", NAME]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(tmp_path / "pkg" / NAME) in err and "sha256" in err


def test_missing_shipped_copy_says_broken_install(shipped: FileSpec, tmp_path: Path) -> None:
    (tmp_path / "pkg" / NAME).unlink()
    with pytest.raises(MissingAssetError) as info:
        resolve_asset(NAME)
    text = str(info.value)
    assert "\n" not in text and "broken install" in text and f"{tmp_path / 'pkg' / NAME} (package data)" in text
    assert f"harness assets fetch {NAME}" in text


def test_fetch_of_a_shipped_asset_downloads_nothing(shipped: FileSpec, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["assets", "fetch", NAME]) == 0  # the table URL is unreachable: nothing may be downloaded
    assert "already present" in capsys.readouterr().out and _leftovers(shipped) == []


# ------------------------------------------------------------------------ one fetch system for assets and weights


@pytest.fixture
def both(blob: FileSpec, monkeypatch: pytest.MonkeyPatch) -> dict[str, tuple[FileTable, str]]:
    """kind -> (table, a name in it): assets with ``blob``, weights with viclip-b; an empty cache, no variables set."""
    for spec in KNOWN_WEIGHTS.values():
        monkeypatch.delenv(spec.env_var, raising=False)
    return {"assets": (assets.ASSET_FILES, NAME), "weights": (WEIGHT_FILES, "viclip-b")}


def test_assets_and_weights_share_one_entry_type_one_resolver_and_one_command() -> None:
    entries = [*assets.ASSETS.values(), *KNOWN_WEIGHTS.values(), weight_spec("clip:ViT-B-32/openai")]
    assert entries and all(type(e) is FileSpec for e in entries)
    assert type(assets.ASSET_FILES) is FileTable and type(WEIGHT_FILES) is FileTable
    assert issubclass(MissingAssetError, MissingFileError) and issubclass(MissingWeightsError, MissingFileError)
    parser = argparse.ArgumentParser(prog="harness")
    add_file_commands(parser.add_subparsers(dest="command"))
    for kind, table in (("assets", assets.ASSET_FILES), ("weights", WEIGHT_FILES)):
        handler = parser.parse_args([kind, "list"]).handler
        assert handler.func is run_files_cli and handler.args == (table,), kind


@pytest.mark.parametrize("kind", ["assets", "weights"])
def test_a_missing_file_names_every_path_tried_and_the_fetch_command(both, kind: str,
                                                                    capsys: pytest.CaptureFixture[str]) -> None:
    table, name = both[kind]
    spec, command = table.spec(name), f"harness {kind} fetch {name}"
    with pytest.raises(MissingFileError) as info:
        table.locate(name)
    text = str(info.value)
    assert "\n" not in text and f"{spec.cache_path} (cache)" in text and command in text
    assert info.value.tried[-1] == f"{spec.cache_path} (cache)" and info.value.fetch_command == command
    assert "(not set)" in info.value.tried[0]  # the variable that would name the file
    assert main([kind, "path", name]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{spec.cache_path} (cache)" in err and command in err


@pytest.mark.parametrize("kind", ["assets", "weights"])
@pytest.mark.parametrize("known", ["sha256", "size"])
def test_a_wrong_sha256_or_size_is_refused_on_download_and_on_load(both, kind: str, known: str,
                                                                  monkeypatch: pytest.MonkeyPatch,
                                                                  tmp_path: Path) -> None:
    table, name = both[kind]
    good, bad = hashlib.sha256(DATA).hexdigest(), hashlib.sha256(DATA + b"!").hexdigest()
    spec = replace(table.spec(name), sha256=good if known == "sha256" else None, approx_size=None,
                   size=len(DATA) if known == "size" else None)
    monkeypatch.setitem(table.entries, name, spec)
    wrong, right = tmp_path / "wrong.bin", tmp_path / "right.bin"
    wrong.write_bytes(DATA + b"!")
    right.write_bytes(DATA)
    why = f"sha256 {bad}, expected {good}" if known == "sha256" else f"{len(DATA) + 1} bytes, expected {len(DATA)}"
    with pytest.raises(table.error, match=re.escape(f"from {wrong.as_uri()} has {why}; nothing was saved")):
        table.fetch(name, url=wrong.as_uri(), progress=False)
    assert not spec.cache_folder.exists() or not any(spec.cache_folder.iterdir())  # nothing left behind
    spec.cache_folder.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(wrong, spec.cache_path)  # a wrong file where the cache keeps it
    with pytest.raises(table.error, match=re.escape(f"{spec.cache_path} is not {table.noun} {name!r}: {why}")):
        table.locate(name)
    assert main([kind, "fetch", name, "--url", right.as_uri()]) == 0  # a good download replaces it
    assert table.locate(name) == ("cache", spec.cache_path) and spec.cache_path.read_bytes() == DATA
