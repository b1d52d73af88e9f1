"""How a return becomes a normalised score: ``max-return`` (return / max_return, the MVR paper's 1000 for
HumanoidBench) or ``random-success`` (HumanoidBench's and SimBa's (R - R_random) / (R_success_bar - R_random)).

Random-policy returns are data the harness measured (`RANDOM_RETURNS`, written by
``python -m harness.random_returns``); a task without one cannot be normalised that way (NaN, reported).
Success-rate tasks stay as they are under every scheme. The optimality gap's threshold is 1 in normalised
units either way: max_return under ``max-return``, the success bar under ``random-success``.
"""

from __future__ import annotations

import json
import math
from functools import cache
from pathlib import Path
from typing import Any

NORMALISATIONS = ("max-return", "random-success")
"""Valid ``normalisation`` names (``harness report --normalise``)."""
DESCRIPTIONS = {"max-return": "return / max_return",
                "random-success": "(return - random return) / (success bar - random return)"}
RANDOM_RETURNS = Path(__file__).parent / "baselines" / "random-policy.json"
"""Mean returns of a uniform random policy per task, measured by ``python -m harness.random_returns``."""


def check_normalisation(name: str) -> str:
    if name not in NORMALISATIONS:
        raise ValueError(f"unknown normalisation {name!r}; valid: {', '.join(NORMALISATIONS)}")
    return name


@cache
def random_returns(path: Path = RANDOM_RETURNS) -> dict[str, Any]:
    """The measured random-policy table: ``{"tasks": {"humanoid/walk": {"mean": .., "std": .., ...}}, ...}``."""
    if not path.is_file():
        raise FileNotFoundError(f"no random-policy returns at {path}; measure them with "
                                "python -m harness.random_returns --suite humanoid")
    return json.loads(path.read_text())


def random_return(suite: str, task: str, path: Path = RANDOM_RETURNS) -> float | None:
    """The measured mean random-policy return of ``suite/task`` (None where none was measured)."""
    entry = random_returns(path).get("tasks", {}).get(f"{suite}/{task}")
    return None if entry is None else float(entry["mean"])


def normalise(value: float, metric: str, max_return: float | None, success_bar: float | None,
              scheme: str = "max-return", random: float | None = None) -> float:
    """The normalised score of ``value`` (a return or a success rate) under ``scheme``; NaN where undefined."""
    if metric == "success":
        return value
    if scheme == "max-return":
        return value / max_return if max_return else math.nan
    check_normalisation(scheme)
    if random is None or success_bar is None or success_bar == random:
        return math.nan
    return (value - random) / (success_bar - random)
