"""The paper's experiments as data: named grids of runs (`GRIDS`), stdlib only.

A data floor on `core/`, below the runtime: ``harness sweep --grid NAME`` expands these grids
(`harness.sweep`), and nothing here imports the harness, the tasks or the methods.
"""

from experiments.grids import (
    ABLATION_TASKS,
    CW10_SEEDS,
    GRIDS,
    HUMANOID_SEEDS,
    MAIN_METHODS,
    PAPER_GRID,
    Block,
    Grid,
)

__all__ = ["ABLATION_TASKS", "CW10_SEEDS", "GRIDS", "HUMANOID_SEEDS", "MAIN_METHODS", "PAPER_GRID", "Block", "Grid"]
