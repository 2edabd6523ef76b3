# The two commands of the README: `make demo` and `make test`. Each creates .venv if missing.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
PIP := $(PY) -m pip
# torch comes first and pinned: a plain `torch` requirement can pull a multi-GB CUDA build,
# and SB3 runs these small MLPs faster on the CPU anyway.
TORCH ?= torch==2.13.0
export MUJOCO_GL ?= egl

.PHONY: demo test bench clean

$(VENV)/.installed: setup.py
	test -d $(VENV) || $(PYTHON) -m venv $(VENV)
	$(PIP) install --quiet --upgrade pip
	$(PIP) install --quiet "$(TORCH)"
	$(PIP) install --quiet -e ".[dev]"
	touch $@

demo: $(VENV)/.installed
	$(PY) -m gym_morph.demo

test: $(VENV)/.installed
	$(PY) -m pytest -q

bench: $(VENV)/.installed
	$(PY) benchmarks/env_throughput.py

clean:
	rm -rf $(VENV) *.egg-info .pytest_cache
