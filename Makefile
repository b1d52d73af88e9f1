# mvr-harness: `make demo` trains a short real run; `make test` runs ruff, mypy and the test suite.
# Both create .venv when missing and install everything first (pip, and OSMesa on CPU-only Debian).
# Everything a clone needs to run and test ships in it (HumanoidBench's ankle mesh is package data of core/).

VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# Accelerator builds: `cuda` where an NVIDIA driver answers (nvidia-smi -L), else `cpu`; override with
# `make install ACCEL=cpu` or `ACCEL=cuda`.
ACCEL ?= $(shell nvidia-smi -L >/dev/null 2>&1 && echo cuda || echo cpu)
ifeq ($(filter $(ACCEL),cpu cuda),)
$(error ACCEL=$(ACCEL) is not an accelerator build; use ACCEL=cpu or ACCEL=cuda)
endif
# torch: the same pin for both; pip takes a local CPU wheel where one is offered (pip's find-links), else PyPI's
# build (CUDA on Linux x86_64). TORCH_INDEX: an extra index for torch, e.g. https://download.pytorch.org/whl/cpu
# for the small CPU build on a laptop, or https://download.pytorch.org/whl/cu128 for a given CUDA.
TORCH_SPEC ?= torch==2.13.0
TORCH_INDEX ?=
TORCH_PIP_ARGS := $(if $(TORCH_INDEX),--extra-index-url $(TORCH_INDEX),)
# cuda: the CUDA jaxlib (extra `cuda` = jax[cuda12]), so the agent (SBX/JAX) trains on the GPU like the VLM.
EXTRAS_cpu := dev,ray
EXTRAS_cuda := dev,ray,cuda
EXTRAS := $(EXTRAS_$(ACCEL))
PYTEST_ARGS ?=
# Test processes (pytest-xdist): one per core, at most 4 (each holds its own JAX, torch and MuJoCo); on CI's 2 cores
# the suite takes about 12 min instead of 20. TEST_WORKERS=0 runs every test in one process (e.g. for pdb).
TEST_WORKERS ?= auto
export XLA_FLAGS ?= --xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1

.PHONY: install demo test lint typecheck doctor clean-demo

install: $(STAMP)

# The stamp holds the build it installed: a different ACCEL (or a changed pyproject.toml) reinstalls.
$(STAMP): pyproject.toml $(if $(filter $(ACCEL),$(shell cat $(STAMP) 2>/dev/null)),,FORCE)
	@test -x $(PY) || python3 -m venv $(VENV)
	@echo "installing for ACCEL=$(ACCEL) (torch: $(TORCH_SPEC); extras: $(EXTRAS))"
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q $(TORCH_PIP_ARGS) "$(TORCH_SPEC)"
	$(PY) -m pip install -q $(TORCH_PIP_ARGS) -e ".[$(EXTRAS)]" "$(TORCH_SPEC)"
	@# open_clip's code and BPE vocabulary without its torchvision dependency (a CUDA torch on CPU machines);
	@# the harness's own preprocessing never needs torchvision. GPU users: pip install -e ".[clip]".
	$(PY) -m pip install -q --no-deps "open-clip-torch>=2.24,<5"
	@bash scripts/install-gl.sh
ifeq ($(ACCEL),cuda)
	@$(PY) -c "import torch, sys; sys.exit(0 if torch.version.cuda else 1)" || echo "warning: ACCEL=cuda but the \
	installed torch is a CPU build; rerun with TORCH_INDEX=https://download.pytorch.org/whl/cu128 (or your CUDA)" >&2
endif
	@echo "$(ACCEL)" > $(STAMP)

FORCE:

demo: install
	$(PY) scripts/demo.py

test: install
	$(VENV)/bin/ruff check .
	$(VENV)/bin/mypy
	$(PY) -m pytest -q -n $(TEST_WORKERS) --maxprocesses=4 $(PYTEST_ARGS)

lint: install
	$(VENV)/bin/ruff check .

# mypy over the packages ([tool.mypy] in pyproject.toml); part of `make test`. About 1-2 min from a clean clone on
# CI's 2 cores, seconds once .mypy_cache/ holds the last run.
typecheck: install
	$(VENV)/bin/mypy

# What a run here would use (JAX/torch devices, GL, weights, assets, versions) and what is missing.
doctor: install
	$(VENV)/bin/harness doctor
