"""SimBa's RSNorm (Lee et al. 2024): running mean and variance of the stored observations (``agent.normalize_obs``).

The buffer keeps raw states and updates the statistics; sampled batches and the policy's observations
(`runtime.agents.overrides.HarnessPolicy`) are normalised.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.running_mean_std import RunningMeanStd


class ObsNormalizer(RunningMeanStd):
    """SimBa's RSNorm: running mean and variance of every stored observation; ``(x - mean) / sqrt(var + 1e-8)``.

    Updated once per vector-env step with the states the buffer stores (s_t of every env), used for acting,
    evaluation and every sampled batch; float64 statistics, float32 results.
    """

    EPS = 1e-8

    def __init__(self, dim: int) -> None:
        super().__init__(shape=(dim,))

    def normalize(self, obs: Any) -> np.ndarray:
        return ((np.asarray(obs, np.float64) - self.mean) / np.sqrt(self.var + self.EPS)).astype(np.float32)

    def state_arrays(self) -> dict[str, np.ndarray]:
        return {"mean": self.mean.copy(), "var": self.var.copy(), "count": np.asarray(self.count, np.float64)}

    def load_state_arrays(self, arrays: dict[str, Any]) -> None:
        mean = np.asarray(arrays["mean"], np.float64)
        if mean.shape != self.mean.shape:
            raise ValueError(f"observation statistics have shape {mean.shape}, this agent's {self.mean.shape}")
        self.mean, self.var = mean, np.asarray(arrays["var"], np.float64)
        self.count = float(np.asarray(arrays["count"]))


def obs_normalizer(model: Any) -> ObsNormalizer | None:
    """The agent's observation normaliser (``agent.normalize_obs``), or None."""
    return getattr(model, "obs_norm", None)
