"""Shared test setup: CPU-only offscreen rendering and quiet, single-threaded JAX."""

import os

os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1")
os.environ.setdefault("JAX_PLATFORMS", "cpu")

import harness  # noqa: E402,F401  (selects MUJOCO_GL before anything imports mujoco)
