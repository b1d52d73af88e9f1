"""mvr-harness: train and evaluate RL agents with VLM rewards on MetaWorld CW10 and humanoid tasks."""

from harness.gl import configure_gl

configure_gl()

__version__ = "0.1.0"
