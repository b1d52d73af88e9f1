"""One training run: its resolved config, the session that trains it, agents, run directory, envs, shaping (eq. 8),
segments, video scoring, recordings, observations and evaluation. Commands and sweeps live in `harness`."""

import core  # noqa: F401  (GL backend before mujoco)
