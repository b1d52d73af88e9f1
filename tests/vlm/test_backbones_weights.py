"""Weight resolution (explicit, env var, cache), the missing-weights message, fetch + verification, the CLI."""

from __future__ import annotations

import argparse
import json

import pytest

from core import fetch
from core.registry import UnknownNameError
from harness.files_cli import add_files_cli, cmd_fetch, cmd_list, cmd_path
from vlm.backbones import make_backbone, weights
from vlm.backbones.weights import (
    KNOWN_WEIGHTS,
    WEIGHT_FILES,
    MissingWeightsError,
    WeightsVerificationError,
    fetch_weights,
    resolve_backbone_weights,
    resolve_weights,
)


@pytest.fixture(autouse=True)
def _isolated_cache(tmp_path, monkeypatch: pytest.MonkeyPatch):  # noqa: ANN202
    monkeypatch.setenv("MVR_HARNESS_CACHE", str(tmp_path / "cache"))
    for spec in KNOWN_WEIGHTS.values():
        monkeypatch.delenv(spec.env_var, raising=False)
    return tmp_path / "cache"


def test_known_weights_table_names_repos_files_and_env_vars() -> None:
    assert KNOWN_WEIGHTS["viclip-l"].repo_id == "OpenGVLab/ViCLIP"
    assert KNOWN_WEIGHTS["viclip-l"].filename == "ViClip-InternVid-10M-FLT.pth"
    assert KNOWN_WEIGHTS["viclip-l-hf"].repo_id == "OpenGVLab/ViCLIP-L-14-hf"
    assert KNOWN_WEIGHTS["viclip-b"].repo_id == "OpenGVLab/ViCLIP-B-16-hf"
    assert KNOWN_WEIGHTS["viclip-l"].env_var == "MVR_HARNESS_VICLIP_L"
    assert KNOWN_WEIGHTS["clip:ViT-H-14/laion2b_s32b_b79k"].repo_id == "laion/CLIP-ViT-H-14-laion2B-s32B-b79K"
    assert KNOWN_WEIGHTS["s3d-howto100m"].filename == "s3d_howto100m.pth"
    assert KNOWN_WEIGHTS["s3d-howto100m-dict"].filename == "s3d_dict.npy"


def test_missing_weights_message_names_every_path_tried_and_the_fetch_command(_isolated_cache) -> None:
    with pytest.raises(MissingWeightsError) as err:
        resolve_backbone_weights("viclip-l")
    msg = str(err.value)
    assert "$MVR_HARNESS_VICLIP_L (not set)" in msg and "$MVR_HARNESS_VICLIP_L_HF (not set)" in msg
    assert str(_isolated_cache / "weights" / "viclip-l" / "ViClip-InternVid-10M-FLT.pth") in msg
    assert str(_isolated_cache / "weights" / "viclip-l-hf" / "model.safetensors") in msg
    assert "harness weights fetch viclip-l" in msg
    # the backbone factory fails the same way, before building any model
    with pytest.raises(MissingWeightsError, match="harness weights fetch viclip-b"):
        make_backbone("viclip-b")
    with pytest.raises(MissingWeightsError, match="harness weights fetch s3d-howto100m"):
        make_backbone("s3d-howto100m")


def test_resolution_order_explicit_then_env_then_cache(tmp_path, monkeypatch: pytest.MonkeyPatch,
                                                       _isolated_cache) -> None:
    cached = KNOWN_WEIGHTS["viclip-b"].cache_path
    cached.parent.mkdir(parents=True)
    cached.write_bytes(b"cache")
    assert resolve_weights("viclip-b") == cached
    env_file = tmp_path / "env.safetensors"
    env_file.write_bytes(b"env")
    monkeypatch.setenv("MVR_HARNESS_VICLIP_B", str(env_file))
    assert resolve_weights("viclip-b") == env_file
    explicit = tmp_path / "mine.safetensors"
    explicit.write_bytes(b"x")
    assert resolve_weights("viclip-b", explicit) == explicit
    with pytest.raises(MissingWeightsError, match="explicit path: no such file"):
        resolve_weights("viclip-b", tmp_path / "nope.safetensors")
    monkeypatch.setenv("MVR_HARNESS_VICLIP_B", str(tmp_path / "gone.safetensors"))
    with pytest.raises(MissingWeightsError, match=r"from \$MVR_HARNESS_VICLIP_B: no such file"):
        resolve_weights("viclip-b")


def test_viclip_l_accepts_either_official_file(_isolated_cache) -> None:
    hf = KNOWN_WEIGHTS["viclip-l-hf"].cache_path
    hf.parent.mkdir(parents=True)
    hf.write_bytes(b"hf")
    assert resolve_backbone_weights("viclip-l") == hf
    pth = KNOWN_WEIGHTS["viclip-l"].cache_path
    pth.parent.mkdir(parents=True)
    pth.write_bytes(b"pth")
    assert resolve_backbone_weights("viclip-l") == pth  # the InternVideo .pth first


def test_any_clip_name_gets_a_spec_and_unknown_names_list_the_valid_ones() -> None:
    spec = weights.weight_spec("clip:ViT-B-32/laion2b_s34b_b79k")
    assert spec.env_var == "MVR_HARNESS_CLIP_VIT_B_32_LAION2B_S34B_B79K"
    assert spec.cache_folder.name == "clip-ViT-B-32-laion2b_s34b_b79k"
    with pytest.raises(UnknownNameError) as err:
        weights.weight_spec("viclip-xl")
    assert "viclip-l" in str(err.value) and "s3d-howto100m" in str(err.value)


def test_fetch_downloads_into_the_cache_verifies_and_records(monkeypatch: pytest.MonkeyPatch) -> None:
    calls = []

    def fake_hub(repo_id: str, filename: str, revision: str | None, folder):  # noqa: ANN001, ANN202
        calls.append((repo_id, filename))
        (folder / filename).write_bytes(b"w" * 1000)
        return folder / filename

    monkeypatch.setattr(fetch, "hub_download", fake_hub)
    monkeypatch.setitem(KNOWN_WEIGHTS, "viclip-b", weights.weight_file(
        "viclip-b", "model.safetensors", "MVR_HARNESS_VICLIP_B", "test", repo_id="OpenGVLab/ViCLIP-B-16-hf", size=1000))
    path = fetch_weights("viclip-b")
    assert calls == [("OpenGVLab/ViCLIP-B-16-hf", "model.safetensors")]
    assert path == KNOWN_WEIGHTS["viclip-b"].cache_path and resolve_weights("viclip-b") == path
    record = json.loads(path.with_name("model.safetensors.json").read_text())
    assert record["size"] == 1000 and len(record["sha256"]) == 64
    assert fetch_weights("viclip-b") == path and len(calls) == 1  # cached: no second download
    path.write_bytes(b"short")  # a file that changed since it was fetched is refused
    with pytest.raises(WeightsVerificationError, match="truncated"):
        resolve_weights("viclip-b")


def test_fetch_rejects_a_file_of_the_wrong_size_or_hash(monkeypatch: pytest.MonkeyPatch, tmp_path) -> None:
    src = tmp_path / "truncated.pth"
    src.write_bytes(b"truncated")
    spec = weights.weight_file("s3d-howto100m", "s3d_howto100m.pth", "MVR_HARNESS_S3D", "test", url=src.as_uri(),
                               size=10**6)
    monkeypatch.setitem(KNOWN_WEIGHTS, "s3d-howto100m", spec)
    with pytest.raises(WeightsVerificationError, match="9 bytes, expected 1000000; nothing was saved"):
        fetch_weights("s3d-howto100m")
    assert not spec.cache_folder.exists() or list(spec.cache_folder.iterdir()) == []  # nothing left in the cache
    monkeypatch.setitem(KNOWN_WEIGHTS, "s3d-howto100m", weights.weight_file(
        "s3d-howto100m", "s3d_howto100m.pth", "MVR_HARNESS_S3D", "test", url=src.as_uri(), sha256="0" * 64))
    with pytest.raises(WeightsVerificationError, match="has sha256 [0-9a-f]{64}, expected 0{64}"):
        fetch_weights("s3d-howto100m")
    assert list(spec.cache_folder.iterdir()) == []


def test_cli_functions(capsys: pytest.CaptureFixture[str], tmp_path, monkeypatch: pytest.MonkeyPatch) -> None:
    assert cmd_list(WEIGHT_FILES) == 0
    out = capsys.readouterr().out
    assert "viclip-l" in out and "missing" in out and "MVR_HARNESS_VICLIP_L" in out
    assert cmd_path(WEIGHT_FILES, "viclip-b") == 2
    assert "harness weights fetch viclip-b" in capsys.readouterr().err
    f = tmp_path / "w.safetensors"
    f.write_bytes(b"1")
    monkeypatch.setenv("MVR_HARNESS_VICLIP_B", str(f))
    assert cmd_path(WEIGHT_FILES, "viclip-b") == 0 and capsys.readouterr().out.strip() == str(f)
    monkeypatch.setattr(fetch, "hub_download", lambda *a: (_ for _ in ()).throw(ImportError("no hub")))
    assert cmd_fetch(WEIGHT_FILES, "viclip-l") == 2 and "no hub" in capsys.readouterr().err
    parser = argparse.ArgumentParser(prog="harness")
    add_files_cli(parser.add_subparsers(dest="command"), WEIGHT_FILES)
    args = parser.parse_args(["weights", "path", "viclip-b"])
    assert args.handler(args) == 0
    assert parser.parse_args(["weights", "fetch", "viclip-l", "--force"]).force is True


def test_download_flag_fetches_missing_weights_instead_of_failing(monkeypatch: pytest.MonkeyPatch) -> None:
    def fake_hub(repo_id: str, filename: str, revision: str | None, folder):  # noqa: ANN001, ANN202
        (folder / filename).write_bytes(b"w")
        return folder / filename

    monkeypatch.setattr(fetch, "hub_download", fake_hub)
    with pytest.raises(MissingWeightsError):
        resolve_backbone_weights("viclip-l")
    with pytest.warns(UserWarning, match="expected about"):  # 1 byte is far from ViCLIP-L's ~1.7 GB
        path = resolve_backbone_weights("viclip-l", download=True)
    assert path == KNOWN_WEIGHTS["viclip-l"].cache_path and path.read_bytes() == b"w"
