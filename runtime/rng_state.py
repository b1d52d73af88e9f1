"""The process-wide random generators (numpy's, Python's, torch's) as JSON, for checkpoints: a resume continues
every draw where the killed run stopped."""

from __future__ import annotations

import random
from typing import Any

import numpy as np


def global_rng_state() -> dict[str, Any]:
    # numpy's stub says get_state() returns the dict (legacy=False); its default is legacy=True, the tuple
    state = {"numpy": _np_state_to_json(np.random.get_state()),  # type: ignore[arg-type]
             "python": _py_state_to_json(random.getstate())}
    try:
        import torch

        state["torch"] = torch.get_rng_state().tolist()
    except ImportError:  # pragma: no cover
        pass
    return state


def set_global_rng_state(state: dict[str, Any]) -> None:
    n = state["numpy"]
    np.random.set_state((n[0], np.asarray(n[1], dtype=np.uint32), n[2], n[3], n[4]))
    p = state["python"]
    random.setstate((p[0], tuple(p[1]), p[2]))
    if "torch" in state:
        import torch

        torch.set_rng_state(torch.tensor(state["torch"], dtype=torch.uint8))


def _np_state_to_json(s: tuple) -> list:
    return [s[0], s[1].tolist(), int(s[2]), int(s[3]), float(s[4])]


def _py_state_to_json(s: tuple) -> list:
    return [s[0], list(s[1]), s[2]]
