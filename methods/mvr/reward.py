"""r_VLM(s) = mean over reference states s' of log sigma(f(s) - f(s')) (paper eq. (9), ``eq:r_vlm``), tabulated.

f is a scalar in [-1, 1], so r_VLM = G(f(s)) with G(a) = mean_j log sigma(a - f_j), a smooth increasing
function of one variable. G is evaluated exactly on a uniform grid once per update and linearly
interpolated: since |G''| <= 1/4, the error is at most h^2/32 (h the grid step: under 1e-8 for 4097 points).
"""

from __future__ import annotations

import numpy as np


def log_sigmoid(x: np.ndarray) -> np.ndarray:
    """log(1 / (1 + exp(-x))) without overflow."""
    return -np.logaddexp(0.0, -x)


def direct_r_vlm(f_states: np.ndarray, f_ref: np.ndarray) -> np.ndarray:
    """The definition, O(B * K): mean_j log sigma(f(s) - f_ref_j) for each state."""
    return log_sigmoid(np.asarray(f_states, np.float64)[:, None] - np.asarray(f_ref, np.float64)[None, :]).mean(1)


class TabulatedReward:
    """G(a) on a grid over [-1, 1] (f's range), evaluated by linear interpolation."""

    def __init__(self, f_ref: np.ndarray, points: int = 4097) -> None:
        if len(f_ref) == 0:
            raise ValueError("the reference set is empty: no r_VLM before the first reference segment")
        self.grid = np.linspace(-1.0, 1.0, points)
        self.values = np.empty(points)
        ref = np.asarray(f_ref, np.float64).ravel()
        for lo in range(0, points, 512):  # bounded memory for large reference sets
            self.values[lo:lo + 512] = direct_r_vlm(self.grid[lo:lo + 512], ref)
        self.f_ref = ref

    def __call__(self, f_states: np.ndarray) -> np.ndarray:
        return np.interp(np.asarray(f_states, np.float64), self.grid, self.values).astype(np.float32)
