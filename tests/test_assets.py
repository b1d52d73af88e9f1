"""core.assets: resolution order, the missing-asset message, sha256 checks, download and ``harness assets``."""

from __future__ import annotations

import hashlib
import http.server
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest

import core.assets as assets
from core.assets import AssetError, AssetSpec, MissingAssetError, fetch_asset, resolve_asset
from harness.cli import main

NAME = "test/blob.bin"
DATA = b"mvr-harness asset test\n" * 100


@pytest.fixture
def blob(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> AssetSpec:
    """A known asset ``test/blob.bin`` with DATA's hash, an empty cache and no assets folder."""
    spec = AssetSpec(NAME, "http://127.0.0.1:9/unused", hashlib.sha256(DATA).hexdigest(), len(DATA), "none", "test")
    monkeypatch.setitem(assets.ASSETS, NAME, spec)
    monkeypatch.setenv(assets.CACHE_ENV, str(tmp_path / "cache"))
    monkeypatch.delenv(assets.ASSETS_ENV, raising=False)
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
    assert spec.size == 439_484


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
