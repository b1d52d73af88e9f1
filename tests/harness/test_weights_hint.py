"""A missing weight file's error names the way the command at hand takes a path: ``harness weights path``
``--weights``; ``run``, ``probe`` and ``sweep`` ``--set vlm.weights=PATH`` (``obs.weights`` for an encoder's);
commands that take neither (analyze, inspect) only the file's variable."""

from __future__ import annotations

import pytest

from harness.cli import main
from harness.cli_errors import error_text
from vlm.backbones.weights import KNOWN_WEIGHTS, WEIGHT_FILES, MissingWeightsError

TRIED = "weights for 'viclip-b' not found. Tried: $MVR_HARNESS_VICLIP_B (not set);"


@pytest.fixture(autouse=True)
def no_weights(tmp_path, monkeypatch):
    """An empty cache and no weights variable set: every weight file is missing."""
    monkeypatch.setenv("MVR_HARNESS_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv("MVR_HARNESS_DEBUG", raising=False)
    for spec in KNOWN_WEIGHTS.values():
        monkeypatch.delenv(spec.env_var, raising=False)


def _err(capsys, argv: list[str]) -> str:
    try:
        rc = main(argv)
    except SystemExit as exc:
        rc = exc.code
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1, err
    return err


def _missing(name: str) -> MissingWeightsError:
    with pytest.raises(MissingWeightsError) as err:
        WEIGHT_FILES.resolve(name)
    return err.value


def test_run_names_its_set_key_not_weights(capsys, tmp_path):
    err = _err(capsys, ["run", "--method", "mvr", "--backbone", "viclip-b", "--task", "push", "--steps", "1000",
                        "--out", str(tmp_path / "runs")])
    assert err.startswith(f"harness run: error: {TRIED}"), err
    assert err.endswith("Download it with: harness weights fetch viclip-b (or point $MVR_HARNESS_VICLIP_B at an "
                        "existing file, or pass --set vlm.weights=PATH)"), err
    assert "--weights" not in err


def test_probe_names_its_set_key_not_weights(capsys, tmp_path):
    err = _err(capsys, ["probe", "--task", "push", "--method", "mvr", "--backbone", "viclip-b", "--no-fit",
                        "--cache", str(tmp_path / "probe")])
    assert err.startswith(f"harness probe: error: {TRIED}"), err
    assert "or pass --set vlm.weights=PATH)" in err and "--weights" not in err


def test_the_set_key_the_hint_names_is_one_probe_and_run_accept(capsys, tmp_path):
    """``--set vlm.weights=PATH`` reaches the backbone: a path that is no file is named as the explicit path."""
    err = _err(capsys, ["probe", "--task", "push", "--method", "mvr", "--backbone", "viclip-b", "--no-fit",
                        "--cache", str(tmp_path / "probe"), "--set", f"vlm.weights={tmp_path}/nope.safetensors"])
    assert f"Tried: {tmp_path}/nope.safetensors (explicit path: no such file)" in err, err


def test_weights_path_keeps_its_own_flag(capsys):
    err = _err(capsys, ["weights", "path", "viclip-b"])
    assert err.startswith(f"harness weights path: error: {TRIED}"), err
    assert err.endswith("(or point $MVR_HARNESS_VICLIP_B or --weights at an existing file)"), err


@pytest.mark.parametrize("command, ending", [
    ("weights", "(or point $MVR_HARNESS_VICLIP_B or --weights at an existing file)"),
    ("run", "(or point $MVR_HARNESS_VICLIP_B at an existing file, or pass --set vlm.weights=PATH)"),
    ("probe", "(or point $MVR_HARNESS_VICLIP_B at an existing file, or pass --set vlm.weights=PATH)"),
    ("sweep", "(or point $MVR_HARNESS_VICLIP_B at an existing file, or pass --set vlm.weights=PATH)"),
    ("analyze", "(or point $MVR_HARNESS_VICLIP_B at an existing file)"),
    ("inspect", "(or point $MVR_HARNESS_VICLIP_B at an existing file)"),
])
def test_each_command_gets_its_own_hint(command, ending):
    text = error_text(_missing("viclip-b"), command)
    assert text.startswith(TRIED) and text.endswith(ending), text


@pytest.mark.parametrize("name, ending", [
    ("r3m-18", "(or point $MVR_HARNESS_R3M_18 at an existing file, or pass --set obs.weights=PATH)"),
    ("s3d-howto100m-dict", "(or point $MVR_HARNESS_S3D_DICT at an existing file)"),
    ("viclip-l", "(or point $MVR_HARNESS_VICLIP_L at an existing file, or pass --set vlm.weights=PATH)"),
])
def test_a_run_names_the_key_that_takes_that_file(name, ending):
    """An encoder's weights come through obs.weights; a backbone's side files only through their variable."""
    text = error_text(_missing(name), "run")
    assert text.endswith(ending), text


def test_an_explicit_path_that_names_no_file_is_unchanged(tmp_path):
    with pytest.raises(MissingWeightsError) as err:
        WEIGHT_FILES.resolve("viclip-b", tmp_path / "nope")
    assert error_text(err.value, "run") == error_text(err.value, "weights")
    assert "--weights" not in error_text(err.value, "run") and "--set" not in error_text(err.value, "run")
