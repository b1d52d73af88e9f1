"""The nine HumanoidBench-style tasks on Unitree H1 (the ``humanoid`` suite)."""
