"""Safe state-dict loading: safetensors or ``torch.load(weights_only=True)``, strict keys with named errors.

No checkpoint is ever unpickled with arbitrary code: ``.safetensors`` files are read by safetensors,
anything else by torch's weights-only unpickler (tensors, dicts, lists, numbers, strings only).
"""

from __future__ import annotations

import fnmatch
from collections.abc import Iterable, Mapping
from pathlib import Path

import torch

WRAPPER_KEYS = ("model", "state_dict", "module")
"""Top-level keys under which training code nests the weights (InternVideo's .pth uses ``model``)."""

WRAPPER_PREFIXES = ("module.", "model.")
"""Key prefixes that wrappers (DataParallel, a parent module) add to every key; stripped when all keys have one."""

SHOWN_KEYS = 25
"""How many key names an error message lists per kind before summarising the rest."""


class StateDictMismatchError(ValueError):
    """A checkpoint whose keys or shapes do not match the model; the message names them."""

    def __init__(self, source: str, missing: list[str], unexpected: list[str],
                 shape_mismatch: list[tuple[str, tuple[int, ...], tuple[int, ...]]]) -> None:
        self.source, self.missing, self.unexpected, self.shape_mismatch = source, missing, unexpected, shape_mismatch
        parts = [f"checkpoint {source} does not match the model:"]
        if missing:
            parts.append(f"missing keys ({len(missing)}): {_names(missing)}")
        if unexpected:
            parts.append(f"unexpected keys ({len(unexpected)}): {_names(unexpected)}")
        if shape_mismatch:
            shown = ", ".join(f"{k} file {tuple(a)} vs model {tuple(b)}" for k, a, b in shape_mismatch[:SHOWN_KEYS])
            more = f" ... and {len(shape_mismatch) - SHOWN_KEYS} more" if len(shape_mismatch) > SHOWN_KEYS else ""
            parts.append(f"shape mismatches ({len(shape_mismatch)}): {shown}{more}")
        super().__init__("\n  ".join(parts))


def _names(keys: list[str]) -> str:
    more = f" ... and {len(keys) - SHOWN_KEYS} more" if len(keys) > SHOWN_KEYS else ""
    return ", ".join(keys[:SHOWN_KEYS]) + more


def read_state_dict(path: str | Path) -> dict[str, torch.Tensor]:
    """Tensors of a checkpoint file, unwrapped from ``{"model": ...}``-style nesting and ``module.`` prefixes."""
    path = Path(path)
    if path.suffix == ".safetensors":
        from safetensors.torch import load_file

        obj: object = load_file(str(path), device="cpu")
    else:
        obj = torch.load(str(path), map_location="cpu", weights_only=True)
    return unwrap_state_dict(obj, source=str(path))


def unwrap_state_dict(obj: object, source: str = "<state dict>") -> dict[str, torch.Tensor]:
    """The flat name -> tensor map inside a loaded checkpoint object."""
    while isinstance(obj, Mapping) and not _is_flat(obj):
        for key in WRAPPER_KEYS:
            if key in obj and isinstance(obj[key], Mapping):
                obj = obj[key]
                break
        else:
            tops = ", ".join(map(str, list(obj)[:10]))
            raise ValueError(f"{source}: no state dict found (top-level keys: {tops})")
    if not isinstance(obj, Mapping):
        raise ValueError(f"{source}: expected a state dict, got {type(obj).__name__}")
    state = {str(k): v for k, v in obj.items() if isinstance(v, torch.Tensor)}
    for prefix in WRAPPER_PREFIXES:
        if state and all(k.startswith(prefix) for k in state):
            state = {k.removeprefix(prefix): v for k, v in state.items()}
    return state


def _is_flat(obj: Mapping) -> bool:
    return bool(obj) and any(isinstance(v, torch.Tensor) for v in obj.values())


def check_state_dict(model: torch.nn.Module, state: Mapping[str, torch.Tensor], source: str,
                     optional: Iterable[str] = ()) -> None:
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
        raise StateDictMismatchError(source, missing, unexpected, shapes)


def load_checked(model: torch.nn.Module, state: Mapping[str, torch.Tensor], source: str,
                 optional: Iterable[str] = ()) -> None:
    """`check_state_dict`, then copy the tensors in (keys the file may lack keep their initial values)."""
    check_state_dict(model, state, source, optional)
    model.load_state_dict(dict(state), strict=False)
