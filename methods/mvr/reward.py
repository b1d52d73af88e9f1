"""r_VLM(s) = mean over reference states s' of log sigma((f(s) - f(s')) / tau) (paper eq. (9), ``eq:r_vlm``), tabulated.

The temperature tau and the clip are MVR's code's (``mvr.temperature``, ``mvr.reward_clip``): the code draws one
random reference per transition and clips ``w * log sigma(...)`` to [-5, 5]; the harness takes the exact mean over
every reference state of that clipped term (the noise-free version of the same estimator). Since the clip acts on
w times the term, r_VLM itself is floored at -clip / w, and the shaped reward w * r_VLM is as the code's.

f is a scalar in [-1, 1], so r_VLM = G(f(s)) with G(a) = mean_j max(log sigma((a - f_j) / tau), floor), an
increasing function of one variable. G is evaluated exactly on a uniform grid once per update and linearly
interpolated: since |G''| <= 1 / (4 tau^2) away from the floor's kinks, the error is at most h^2 / (32 tau^2)
(h the grid step: under 1e-6 for 4097 points at tau = 0.1); each kink adds at most h / (4 tau) / n_ref.
"""

from __future__ import annotations

import math

import numpy as np


def log_sigmoid(x: np.ndarray) -> np.ndarray:
    """log(1 / (1 + exp(-x))) without overflow."""
    return -np.logaddexp(0.0, -x)


def reward_floor(weight: float, clip: float) -> float:
    """The floor of one reference term of r_VLM that clips w * term to [-clip, clip] (-inf: no clip, or w = 0).

    log sigma is <= 0, so only the lower bound can act: w * term >= -clip  <=>  term >= -clip / w."""
    if clip <= 0 or weight <= 0:
        return -math.inf
    return -clip / weight


def direct_r_vlm(f_states: np.ndarray, f_ref: np.ndarray, temperature: float = 1.0,
                 floor: float = -math.inf) -> np.ndarray:
    """The definition, O(B * K): mean_j max(log sigma((f(s) - f_ref_j) / tau), floor) for each state."""
    diff = np.asarray(f_states, np.float64)[:, None] - np.asarray(f_ref, np.float64)[None, :]
    return np.maximum(log_sigmoid(diff / temperature), floor).mean(1)


class TabulatedReward:
    """G(a) on a grid over [-1, 1] (f's range), evaluated by linear interpolation."""

    def __init__(self, f_ref: np.ndarray, points: int = 4097, temperature: float = 1.0,
                 floor: float = -math.inf) -> None:
        if len(f_ref) == 0:
            raise ValueError("the reference set is empty: no r_VLM before the first reference segment")
        self.grid = np.linspace(-1.0, 1.0, points)
        self.values = np.empty(points)
        ref = np.asarray(f_ref, np.float64).ravel()
        for lo in range(0, points, 512):  # bounded memory for large reference sets
            self.values[lo:lo + 512] = direct_r_vlm(self.grid[lo:lo + 512], ref, temperature, floor)
        self.f_ref = ref

    def __call__(self, f_states: np.ndarray) -> np.ndarray:
        return np.interp(np.asarray(f_states, np.float64), self.grid, self.values).astype(np.float32)
