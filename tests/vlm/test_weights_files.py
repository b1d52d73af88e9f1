"""Weight files as users hand them in: InternVideo's EasyDict config, and every unusable file as one named line.

InternVideo's training code saves ``{"model": state_dict, "config": EasyDict(...)}``; the weights-only
unpickler refuses the EasyDict unless allowlisted, and our allowlist reads exactly that class as a plain
dict. Everything else a file might hold beyond tensors (any other class, a ``__reduce__`` that would run
code, in the zip and the legacy format) is refused without running it, and empty, random, truncated or
mismatched files each fail with ``<path> is not a valid checkpoint for <model>: <why>``.
"""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from vlm.backbones import make_backbone
from vlm.backbones.checkpoint import WeightsFileError, read_state_dict
from vlm.backbones.tokenizer import find_bpe_vocab
from vlm.backbones.viclip import ViCLIPConfig, build_viclip

needs_vocab = pytest.mark.skipif(find_bpe_vocab() is None, reason="CLIP BPE vocab not found")
TINY = ViCLIPConfig(image_size=32, patch_size=8, vision_width=32, vision_layers=2, vision_heads=4, embed_dim=16,
                    text_width=32, text_layers=2, text_heads=4)
PREFIX = "is not a valid checkpoint for viclip-b: "


def _tiny(weights: str | None = None):  # noqa: ANN202
    return make_backbone("viclip-b", weights=weights, config=TINY, random_weights=weights is None, batch_size=2)


class _Marker:
    """Unpickling this would create a file: proof that code ran."""

    def __init__(self, path: str) -> None:
        self.path = path

    def __reduce__(self):  # noqa: ANN204
        return (os.system, (f"touch {self.path}",))


class Unlisted:
    """An ordinary class that no allowlist names."""

    def __init__(self) -> None:
        self.lr = 1e-4


@needs_vocab
def test_an_internvideo_checkpoint_with_an_easydict_config_loads_and_reproduces_embeddings(tmp_path) -> None:
    from easydict import EasyDict

    torch.manual_seed(0)
    src = _tiny()
    config = EasyDict({"model": {"vision_encoder": {"name": "vit_b16", "num_frames": 8}}, "lr": 4e-4,
                       "text_encoder": {"name": "vit_b16"}, "batch_size": [64, 32]})
    path = tmp_path / "ViClip-InternVid-10M-FLT.pth"
    torch.save({"model": src.model.state_dict(), "config": config, "epoch": 9}, path)
    with pytest.raises(pickle.UnpicklingError, match="easydict"):  # what a bare weights-only load does
        torch.load(path, weights_only=True)
    sys.modules.pop("easydict", None)  # the loader never imports the class it allowlists
    torch.manual_seed(7)
    loaded = _tiny(str(path))
    assert "easydict" not in sys.modules
    clips = np.random.default_rng(0).integers(0, 256, (2, 8, 32, 32, 3), dtype=np.uint8)
    np.testing.assert_allclose(loaded.encode_video(clips), src.encode_video(clips), atol=1e-6)
    np.testing.assert_allclose(loaded.encode_text(["a robot"]), src.encode_text(["a robot"]), atol=1e-6)
    state = read_state_dict(path)  # the config came back as plain dicts, not a stand-in class
    assert set(state) == set(src.model.state_dict())


VENDORED_EASYDICT = '''
class EasyDict(dict):
    """A dict whose keys are attributes too, as InternVideo's vendored utils/easydict.py has it."""

    def __init__(self, d=None, **kwargs):
        super().__init__()
        for k, v in {**(d or {}), **kwargs}.items():
            setattr(self, k, v)

    def __setattr__(self, name, value):
        if isinstance(value, dict) and not isinstance(value, EasyDict):
            value = EasyDict(value)
        super().__setattr__(name, value)
        super().__setitem__(name, value)

    __setitem__ = __setattr__
'''


def test_internvideos_vendored_easydict_config_reads_as_a_mapping_without_importing_it(tmp_path) -> None:
    """InternVideo's training code pickles its own copy of the class (``utils.easydict.EasyDict``)."""
    from vlm.backbones.checkpoint import _torch_load, plain_config

    pkg = tmp_path / "src" / "utils"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "easydict.py").write_text(VENDORED_EASYDICT)
    sys.path.insert(0, str(tmp_path / "src"))
    try:
        from utils.easydict import EasyDict  # type: ignore[import-not-found]

        config = EasyDict({"model": {"vision_encoder": {"num_frames": 8}}, "lr": 4e-4, "batch_size": [64, 32]})
        path = tmp_path / "internvideo.pth"
        torch.save({"model": {"w": torch.ones(3)}, "config": config}, path)
    finally:
        sys.path.remove(str(tmp_path / "src"))
        for name in ("utils.easydict", "utils"):
            sys.modules.pop(name, None)
    with pytest.raises(pickle.UnpicklingError, match="utils.easydict"):  # what a bare weights-only load does
        torch.load(path, weights_only=True)
    obj = plain_config(_torch_load(path, None))
    assert "utils.easydict" not in sys.modules  # read as data, never imported or run
    assert obj["config"] == {"model": {"vision_encoder": {"num_frames": 8}}, "lr": 4e-4, "batch_size": [64, 32]}
    assert type(obj["config"]["model"]) is dict
    assert set(read_state_dict(path)) == {"w"}


def test_the_config_reads_as_plain_nested_dicts(tmp_path) -> None:
    from easydict import EasyDict

    from vlm.backbones.checkpoint import _torch_load, plain_config

    path = tmp_path / "cfg.pth"
    torch.save({"model": {"w": torch.ones(2)}, "config": EasyDict({"a": {"b": [1, {"c": 2}]}, "d": "x"})}, path)
    obj = plain_config(_torch_load(path, None))
    assert obj == {"model": {"w": obj["model"]["w"]}, "config": {"a": {"b": [1, {"c": 2}]}, "d": "x"}}
    assert type(obj["config"]) is dict and type(obj["config"]["a"]) is dict and type(obj["config"]["a"]["b"][1]) is dict


@pytest.mark.parametrize("legacy", [False, True], ids=["zip", "legacy"])
def test_any_other_pickled_object_is_refused_without_running_it(tmp_path, legacy: bool) -> None:
    marker = tmp_path / "ran"
    path = tmp_path / "evil.pth"
    torch.save({"model": {"w": torch.zeros(1)}, "x": _Marker(str(marker))}, path,
               _use_new_zipfile_serialization=not legacy)
    with pytest.raises(WeightsFileError) as err:
        read_state_dict(path, "viclip-b")
    assert not marker.exists()
    assert str(err.value).startswith(f"{path} {PREFIX}it holds a pickled Python object (")
    assert "system" in str(err.value) and "\n" not in str(err.value)
    torch.save({"model": {"w": torch.zeros(1)}, "config": Unlisted()}, path, _use_new_zipfile_serialization=not legacy)
    with pytest.raises(WeightsFileError, match=r"pickled Python object \(tests.vlm.test_weights_files.Unlisted\)"):
        read_state_dict(path, "viclip-b")


def _zero(path: Path) -> None:
    path.write_bytes(b"")


def _random(path: Path) -> None:
    path.write_bytes(np.random.default_rng(0).integers(0, 256, 4096, dtype=np.uint8).tobytes())


def _truncated(path: Path) -> None:
    torch.save({"model": build_viclip(TINY).state_dict()}, path)
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])


def _not_a_dict(path: Path) -> None:
    torch.save([torch.zeros(2)], path)


def _no_tensors(path: Path) -> None:
    torch.save({"epoch": 3, "config": {"lr": 1.0}}, path)


def _wrong_keys(path: Path) -> None:
    sd = build_viclip(TINY).state_dict()
    sd.pop("temp")
    torch.save({"model": sd}, path)


def _wrong_shapes(path: Path) -> None:
    torch.save({"model": build_viclip(ViCLIPConfig(**{**TINY.__dict__, "embed_dim": 8})).state_dict()}, path)


BAD_FILES = [
    ("model.pth", _zero, "the file is empty (0 bytes; an interrupted download?)"),
    ("model.safetensors", _zero, "the file is empty (0 bytes"),
    ("model.pth", _random, "not a torch checkpoint (UnpicklingError: "),
    ("model.safetensors", _random, "not a readable safetensors file ("),
    ("model.pth", _truncated, "not a torch checkpoint ("),
    ("model.pth", _not_a_dict, "expected a state dict, got list"),
    ("model.pth", _no_tensors, "no state dict found (top-level keys: epoch, config)"),
    ("model.pth", _wrong_keys, "it does not match the model: missing keys (1): temp"),
    ("model.pth", _wrong_shapes, "it does not match the model: shape mismatches ("),
]


@needs_vocab
@pytest.mark.parametrize(("name", "make", "why"), BAD_FILES,
                         ids=[f"{n}-{m.__name__.strip('_')}" for n, m, _ in BAD_FILES])
def test_every_unusable_file_is_one_line_naming_it_and_why(tmp_path, name: str, make, why: str) -> None:  # noqa: ANN001
    path = tmp_path / name
    make(path)
    with pytest.raises(WeightsFileError) as err:
        _tiny(str(path))
    msg = str(err.value)
    assert msg.startswith(f"{path} {PREFIX}{why}"), msg
    assert "\n" not in msg


def test_the_cli_reports_a_bad_weights_file_in_one_line_and_exit_2(tmp_path) -> None:
    bad = tmp_path / "viclip.pth"
    _random(bad)
    out = subprocess.run([sys.executable, "-m", "harness.cli", "run", "--method", "mvr", "--task", "push",
                          "--backbone", "viclip-b", "--steps", "1000", "--out", str(tmp_path / "runs"),
                          "--set", f"vlm.weights={bad}"], capture_output=True, text=True, timeout=300)
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert lines[-1].startswith(f"harness run: error: {bad} {PREFIX}not a torch checkpoint"), out.stderr
    assert "Traceback" not in out.stderr
