# The two commands of the README: `make demo` and `make test`. Each creates .venv if missing.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
PIP := $(PY) -m pip
RUFF := $(VENV)/bin/ruff
# torch comes first and pinned: a plain `torch` requirement can pull a multi-GB CUDA build,
# and SB3 runs these small MLPs faster on the CPU anyway.
TORCH ?= torch==2.13.0
# Python code checked by ruff (house style: ruff.toml).
LINTED := gym_morph codesign baselines benchmarks tests setup.py

# The demo: a short co-design run of the Hopper at the `small` preset (under 3 minutes on 2 cores,
# install included), then its pictures: the gait's filmstrip and the design's evolution.
DEMO_OUT ?= runs/demo-$(shell date +%Y%m%d-%H%M%S)
DEMO_ARGS ?= --preset small --timesteps 400000 --seed 0 --eval-episodes 20 \
	--stochastic-eval-episodes 10
# `make test`: every test, on one worker per core (pytest-xdist), the slowest ten named at the end;
# the tests of a group (xdist_group: the Warp engine's, which compile kernels) share a worker.
TEST_ARGS ?= -n auto --dist loadgroup --durations=10
# `make check`: the fast subset of the tests for the edit loop (under 90 s on 2 cores).
CHECK_ARGS ?= -m "not heavy and not slow"

.PHONY: demo tour test check lint fix bench clean

# The package and what it runs on (all `make demo` needs) ...
$(VENV)/.installed: setup.py
	test -d $(VENV) || $(PYTHON) -m venv $(VENV)
	$(PIP) install --quiet --upgrade pip
	$(PIP) install --quiet "$(TORCH)"
	$(PIP) install --quiet -e .
	touch $@

# ... and the test extras (pytest, nbmake, Ray, ruff) for `make test`, `make check`, `make lint`.
$(VENV)/.installed-dev: $(VENV)/.installed
	$(PIP) install --quiet -e ".[dev]"
	touch $@

# `make demo`: co-design of MorphHopper-v1 on a small budget, with a progress bar and a summary.
demo: $(VENV)/.installed
	$(PY) -m codesign.cli train MorphHopper-v1 --out $(DEMO_OUT) --pictures $(DEMO_ARGS)
	mkdir -p runs && ln -sfn $(abspath $(DEMO_OUT)) runs/demo  # the notebook's default RUN_DIR

# `make tour`: no learning; every Morph env with random bodies and random actions.
tour: $(VENV)/.installed
	$(PY) -m gym_morph.tour

test: $(VENV)/.installed-dev lint
	$(PY) -m pytest -q $(TEST_ARGS)

check: $(VENV)/.installed-dev lint
	$(PY) -m pytest -q $(CHECK_ARGS)

lint: $(VENV)/.installed-dev
	$(RUFF) check $(LINTED)
	$(RUFF) format --check $(LINTED)

fix: $(VENV)/.installed-dev
	$(RUFF) check --fix $(LINTED)
	$(RUFF) format $(LINTED)

bench: $(VENV)/.installed
	$(PY) benchmarks/env_throughput.py
	$(PY) benchmarks/vec_throughput.py
	$(PY) benchmarks/codesign_overhead.py

clean:
	rm -rf $(VENV) *.egg-info .pytest_cache
