"""Safe state-dict loading: safetensors or ``torch.load(weights_only=True)``, strict keys with named errors.

No checkpoint is ever unpickled with arbitrary code: ``.safetensors`` files are read by safetensors,
anything else by torch's weights-only unpickler (tensors, dicts, lists, numbers, strings only, plus the
config classes of `CONFIG_CLASSES`, read as plain dicts). Every unusable file is one `WeightsFileError` line.
"""

from __future__ import annotations

import collections
import fnmatch
import pickle
import re
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import torch

WRAPPER_KEYS = ("model", "state_dict", "module", "r3m")
"""Top-level keys under which training code nests the weights (InternVideo's .pth uses ``model``, R3M's
``model.pt`` ``r3m``)."""

WRAPPER_PREFIXES = ("module.", "model.")
"""Key prefixes that wrappers (DataParallel, a parent module) add to every key; stripped when all keys have one."""

SHOWN_KEYS = 25
"""How many key names an error message lists per kind before summarising the rest."""


CONFIG_CLASSES = {"easydict.EasyDict": collections.OrderedDict, "utils.easydict.EasyDict": collections.OrderedDict}
"""Config classes that training code pickles beside the weights, read as plain mappings without importing them.

InternVideo's training code saves its ``config`` as an EasyDict (a dict subclass): the pip package's
(``easydict.EasyDict``) or the copy vendored in its ``Data/InternVid`` code (``from utils.easydict import
EasyDict``, pickled as ``utils.easydict.EasyDict``). Torch's weights-only unpickler builds either as an
OrderedDict (the one dict type it may fill and give attributes), and `plain_config` turns that into a dict. Any
other class in a file is still refused, unexecuted."""


class WeightsFileError(ValueError):
    """A weight file that cannot be used: ``<path> is not a valid checkpoint for <model>: <why>`` on one line."""

    def __init__(self, source: str, why: str, model: str | None = None, kind: str = "checkpoint") -> None:
        self.source, self.why, self.model = source, why, model
        target = f" for {model}" if model else ""
        super().__init__(f"{source} is not a valid {kind}{target}: {why}")


class StateDictMismatchError(WeightsFileError):
    """A checkpoint whose keys or shapes do not match the model; the message names them."""

    def __init__(self, source: str, missing: list[str], unexpected: list[str],
                 shape_mismatch: list[tuple[str, tuple[int, ...], tuple[int, ...]]], model: str | None = None) -> None:
        self.missing, self.unexpected, self.shape_mismatch = missing, unexpected, shape_mismatch
        parts = []
        if missing:
            parts.append(f"missing keys ({len(missing)}): {_names(missing)}")
        if unexpected:
            parts.append(f"unexpected keys ({len(unexpected)}): {_names(unexpected)}")
        if shape_mismatch:
            shown = ", ".join(f"{k} file {tuple(a)} vs model {tuple(b)}" for k, a, b in shape_mismatch[:SHOWN_KEYS])
            more = f" ... and {len(shape_mismatch) - SHOWN_KEYS} more" if len(shape_mismatch) > SHOWN_KEYS else ""
            parts.append(f"shape mismatches ({len(shape_mismatch)}): {shown}{more}")
        super().__init__(source, "it does not match the model: " + "; ".join(parts), model)


def _names(keys: list[str]) -> str:
    more = f" ... and {len(keys) - SHOWN_KEYS} more" if len(keys) > SHOWN_KEYS else ""
    return ", ".join(keys[:SHOWN_KEYS]) + more


def read_state_dict(path: str | Path, model: str | None = None) -> dict[str, torch.Tensor]:
    """Tensors of a checkpoint file, unwrapped from ``{"model": ...}``-style nesting and ``module.`` prefixes.

    Any file that cannot be read as weights raises `WeightsFileError` naming it and why (``model``: the
    backbone it was meant for).
    """
    path = Path(path)
    source = str(path)
    try:
        size = path.stat().st_size
    except OSError as e:
        raise WeightsFileError(source, f"cannot be read ({e.strerror or e})", model) from e
    if size == 0:
        raise WeightsFileError(source, "the file is empty (0 bytes; an interrupted download?)", model)
    if path.suffix == ".safetensors":
        from safetensors import SafetensorError
        from safetensors.torch import load_file

        try:
            obj: object = load_file(source, device="cpu")
        except (SafetensorError, OSError, ValueError) as e:
            raise WeightsFileError(source, f"not a readable safetensors file ({_first_line(e)})", model) from e
    else:
        obj = _torch_load(path, model)
    try:
        return unwrap_state_dict(plain_config(obj), source=source)
    except WeightsFileError as e:
        raise WeightsFileError(source, e.why, model) from None


def _torch_load(path: Path, model: str | None) -> object:
    """``torch.load(weights_only=True)`` with the `CONFIG_CLASSES` allowlist; every failure one named line."""
    allow: list[Callable[..., Any] | tuple[Callable[..., Any], str]] = [
        (cls, name) for name, cls in CONFIG_CLASSES.items()]
    try:
        with torch.serialization.safe_globals(allow):
            return torch.load(str(path), map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as e:
        text = str(e)
        found = re.search(r"[Uu]nsupported (?:global: )?GLOBAL ([\w.]+)", text) or re.search(
            r"Can only \w+ for [^\n]+?, but got <class '([\w.]+)'", text)
        if found:
            why = (f"it holds a pickled Python object ({found.group(1)}) that only a trusted, code-running load "
                   "could build; refused without running it (weights must be tensors; re-save them as "
                   "safetensors or a plain state dict)")
        else:  # garbage bytes: torch's message wraps the unpickler's own line in advice about trusting the file
            inner = text.partition("WeightsUnpickler error:")[2].strip().splitlines()
            why = f"not a torch checkpoint (UnpicklingError: {inner[0][:200] if inner else _first_line(e)})"
        raise WeightsFileError(str(path), why, model) from None
    except (RuntimeError, EOFError, OSError, ValueError, KeyError, AttributeError, TypeError, IndexError) as e:
        raise WeightsFileError(str(path), f"not a torch checkpoint ({_first_line(e)})", model) from None


def _first_line(err: BaseException) -> str:
    text = str(err).strip().splitlines()
    first = text[0].split(". ")[0][:200] if text else ""  # torch's zip errors go on with advice sentences
    return f"{type(err).__name__}: {first}" if first else type(err).__name__


def plain_config(obj: object) -> object:
    """The loaded object with every `CONFIG_CLASSES` stand-in (an OrderedDict) turned into a plain dict."""
    if isinstance(obj, Mapping):
        return {k: plain_config(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [plain_config(v) for v in obj]
    if isinstance(obj, tuple):
        return tuple(plain_config(v) for v in obj)
    return obj


def unwrap_state_dict(obj: object, source: str = "<state dict>") -> dict[str, torch.Tensor]:
    """The flat name -> tensor map inside a loaded checkpoint object."""
    while isinstance(obj, Mapping) and not _is_flat(obj):
        for key in WRAPPER_KEYS:
            if key in obj and isinstance(obj[key], Mapping):
                obj = obj[key]
                break
        else:
            tops = ", ".join(map(str, list(obj)[:10]))
            raise WeightsFileError(source, f"no state dict found (top-level keys: {tops})")
    if not isinstance(obj, Mapping):
        raise WeightsFileError(source, f"expected a state dict, got {type(obj).__name__}")
    state = {str(k): v for k, v in obj.items() if isinstance(v, torch.Tensor)}
    for prefix in WRAPPER_PREFIXES:
        if state and all(k.startswith(prefix) for k in state):
            state = {k.removeprefix(prefix): v for k, v in state.items()}
    return state


def _is_flat(obj: Mapping) -> bool:
    return bool(obj) and any(isinstance(v, torch.Tensor) for v in obj.values())


def check_state_dict(model: torch.nn.Module, state: Mapping[str, torch.Tensor], source: str,
                     optional: Iterable[str] = (), name: str | None = None) -> None:
    """Raise `StateDictMismatchError` unless ``state`` has exactly the model's keys and shapes.

    ``optional``: glob patterns of model keys a file may lack (e.g. BatchNorm's ``*.num_batches_tracked``,
    a counter that inference never reads).
    """
    expected = model.state_dict()
    patterns = list(optional)
    missing = [k for k in expected if k not in state and not any(fnmatch.fnmatch(k, p) for p in patterns)]
    unexpected = [k for k in state if k not in expected]
    shapes = [(k, tuple(state[k].shape), tuple(v.shape)) for k, v in expected.items()
              if k in state and tuple(state[k].shape) != tuple(v.shape)]
    if missing or unexpected or shapes:
        raise StateDictMismatchError(source, missing, unexpected, shapes, name)


def load_checked(model: torch.nn.Module, state: Mapping[str, torch.Tensor], source: str,
                 optional: Iterable[str] = (), name: str | None = None) -> None:
    """`check_state_dict`, then copy the tensors in (keys the file may lack keep their initial values)."""
    check_state_dict(model, state, source, optional, name)
    model.load_state_dict(dict(state), strict=False)
