"""mvr-harness: train and evaluate RL agents with VLM rewards on MetaWorld CW10 and humanoid tasks."""

import core  # noqa: F401  (GL backend before mujoco)

__version__ = "0.1.0"
