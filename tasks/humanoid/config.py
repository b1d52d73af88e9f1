"""The humanoid suite's config section (``humanoid.*``): which H1 collision model its tasks build.

The fields moved here from the shared env section (``env.h1_model``, ``env.h1_ankle_mesh``); they enter a run's
identity under those old keys (`core.identity_fields.moved`), so every run id holds and old configs still read.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar, Literal

from core.identity_fields import ALWAYS, NEVER, moved


@dataclass(frozen=True)
class HumanoidConfig:
    """Humanoid suite options: the Unitree H1 model its tasks build."""

    SECTION: ClassVar[str] = "humanoid"

    h1_model: Literal["humanoidbench", "menagerie"] = field(default="humanoidbench",
                                                             metadata=moved("env.h1_model", ALWAYS))
    """H1 collision model: ``humanoidbench`` (HumanoidBench's h1_pos: mesh-hull contacts, its ankle mesh and
    inertia) or ``menagerie`` (today's MuJoCo Menagerie unitree_h1); recorded in the env version. Was
    ``env.h1_model``."""
    h1_ankle_mesh: str = field(default="", metadata=moved("env.h1_ankle_mesh", NEVER))
    """Explicit path of HumanoidBench's ankle mesh (asset ``humanoidbench/h1_ankle_link.stl``, sha256 checked);
    empty: ``$MVR_HARNESS_ASSETS``, then the copy shipped with the package, then the cache. Not part of a run's
    identity. Was ``env.h1_ankle_mesh``."""
