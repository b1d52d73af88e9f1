"""The tests, one folder per top-level package (core, tasks, vlm, methods, runtime, harness, reports, benchmarks)."""
