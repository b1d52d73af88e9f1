# mvr-harness: `make demo` trains a short real run; `make test` runs the test suite.
# Both create .venv when missing and install everything first (pip, and OSMesa on CPU-only Debian).

VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# The CPU wheel here; on GPU machines the same pin resolves to PyPI's CUDA build.
TORCH_SPEC ?= torch==2.13.0
PYTEST_ARGS ?=
export XLA_FLAGS ?= --xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1
# Data files no package ships (HumanoidBench's H1 ankle mesh): the shared copy beside the checkout, when there
# is one and MVR_HARNESS_ASSETS is unset (core/assets.py resolves through it; else the cache).
SHARED_ASSETS := $(abspath $(dir $(abspath $(lastword $(MAKEFILE_LIST))))../shared/assets)
ifeq ($(origin MVR_HARNESS_ASSETS),undefined)
ifneq ($(wildcard $(SHARED_ASSETS)),)
export MVR_HARNESS_ASSETS := $(SHARED_ASSETS)
endif
endif

.PHONY: install demo test lint clean-demo

install: $(STAMP)

$(STAMP): pyproject.toml
	@test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q "$(TORCH_SPEC)"
	$(PY) -m pip install -q -e ".[dev,ray]" "$(TORCH_SPEC)"
	@# open_clip's code and BPE vocabulary without its torchvision dependency (a CUDA torch on CPU machines);
	@# the harness's own preprocessing never needs torchvision. GPU users: pip install -e ".[clip]".
	$(PY) -m pip install -q --no-deps "open-clip-torch>=2.24,<5"
	@bash scripts/install-gl.sh
	@touch $(STAMP)

demo: install
	$(PY) scripts/demo.py

test: install
	$(VENV)/bin/ruff check .
	$(PY) -m pytest -q $(PYTEST_ARGS)

lint: install
	$(VENV)/bin/ruff check .
