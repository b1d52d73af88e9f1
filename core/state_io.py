"""Save nested state (dicts of arrays, numbers, strings, lists) as ``.npz`` + ``.json``, without pickle."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

_ARRAY = "__array__"


def _split(tree: Any, arrays: dict[str, np.ndarray], prefix: str) -> Any:
    if isinstance(tree, dict):
        return {str(k): _split(v, arrays, f"{prefix}{k}/") for k, v in tree.items()}
    if isinstance(tree, list | tuple):
        return [_split(v, arrays, f"{prefix}{i}/") for i, v in enumerate(tree)]
    if isinstance(tree, np.ndarray):
        key = prefix.rstrip("/") or "root"
        arrays[key] = tree
        return {_ARRAY: key}
    if isinstance(tree, np.generic):
        return tree.item()
    if tree is None or isinstance(tree, bool | int | float | str):
        return tree
    raise TypeError(f"cannot save {type(tree).__name__} at {prefix or '/'}: use arrays, numbers, strings, dicts")


def _join(tree: Any, arrays: Any) -> Any:
    if isinstance(tree, dict):
        if set(tree) == {_ARRAY}:
            return np.array(arrays[tree[_ARRAY]])
        return {k: _join(v, arrays) for k, v in tree.items()}
    if isinstance(tree, list):
        return [_join(v, arrays) for v in tree]
    return tree


def save_tree(tree: dict[str, Any], base: Path) -> None:
    """Write ``base.json`` (structure, scalars) and ``base.npz`` (arrays)."""
    arrays: dict[str, np.ndarray] = {}
    skeleton = _split(tree, arrays, "")
    np.savez(base.with_suffix(".npz"), **arrays)  # type: ignore[arg-type]  # (mypy matches ** to allow_pickle)
    base.with_suffix(".json").write_text(json.dumps(skeleton))


def load_tree(base: Path) -> dict[str, Any]:
    """Inverse of `save_tree` (arrays are loaded without pickle)."""
    skeleton = json.loads(base.with_suffix(".json").read_text())
    with np.load(base.with_suffix(".npz"), allow_pickle=False) as z:
        return _join(skeleton, z)
