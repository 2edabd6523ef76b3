# The two commands of the README: `make demo` and `make test`. Each creates .venv if missing.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
PIP := $(PY) -m pip
RUFF := $(VENV)/bin/ruff
# The lock: the exact version of every package that `make demo` installs (requirements/base.txt)
# and that `make test` and CI install (requirements/dev.txt: the test extras too), made by
# `make lock` from setup.py's ranges with pip-tools. `pip install gym-morph` keeps the ranges.
LOCK := requirements/base.txt
LOCK_DEV := requirements/dev.txt
# torch stays at the CPU build (requirements/constraints.txt): a plain `torch` requirement can
# pull a multi-GB CUDA build, and SB3 runs these small MLPs faster on the CPU anyway.
LOCK_CONSTRAINTS := requirements/constraints.txt
PIP_TOOLS := pip-tools==7.6.2
PIP_COMPILE := CUSTOM_COMPILE_COMMAND="make lock" $(VENV)/bin/pip-compile --quiet --strip-extras --no-emit-index-url \
	--no-emit-find-links
# Python code checked by ruff (house style: ruff.toml).
LINTED := gym_morph codesign baselines benchmarks tests setup.py

# The demo: a short co-design run of the Hopper at the `small` preset that starts from the
# universal policy shipped in the package (codesign/policies, `make policy`), then its pictures:
# the gait's filmstrip and the design's evolution. Under 3 minutes on 2 cores after the install;
# its five seeds: results/demo/README.md.
DEMO_OUT ?= runs/demo-$(shell date +%Y%m%d-%H%M%S)
DEMO_ARGS ?= --start-from universal --preset small --timesteps 400000 --seed 0 \
	--eval-episodes 20 --stochastic-eval-episodes 10
# `make test`: every test on pytest-xdist's workers, one per core and one more (a worker waiting
# on a subprocess, Ray or the disk leaves its core to the others; with one per core 1.72 of 2
# cores were busy), the slowest ten named at the end; the tests of a group (xdist_group: the Warp
# engine's, which compile kernels) share a worker. A training fixture is made once a session
# for all workers (tests/conftest.py's made_once). On a fresh clone on 2 cores: 7 min 47 s of
# tests (589 of them; 9 min 38 s with the install). The suite as it was before made_once
# (6c82325) took 9 min 5 s on the same machine within the hour. The machine's speed varies by
# session: that older suite took 8 min 32 s to 12 min 5 s of tests in the two sessions
# before. The slowest test is about 40 s.
TEST_WORKERS ?= $(shell $(PYTHON) -c "import os; print(len(os.sched_getaffinity(0)) + 1)")
TEST_ARGS ?= -n $(TEST_WORKERS) --dist loadgroup --durations=10
# `make check`: the fast subset of the tests for the edit loop, none that trains (50 s on 2 cores).
CHECK_ARGS ?= -m "not heavy and not slow"

.PHONY: demo policy tour test check lint fix bench lock clean

# The package and what it runs on (all `make demo` needs), at the lock's versions ...
$(VENV)/.installed: setup.py $(LOCK)
	test -d $(VENV) || $(PYTHON) -m venv $(VENV)
	$(PIP) install --quiet --upgrade pip
	$(PIP) install --quiet -r $(LOCK)
	$(PIP) install --quiet --no-deps -e .
	touch $@

# ... and the test extras (pytest, nbmake, Ray, SBX, MuJoCo Warp, ruff) for `make test`,
# `make check`, `make lint`.
$(VENV)/.installed-dev: $(VENV)/.installed $(LOCK_DEV)
	$(PIP) install --quiet -r $(LOCK_DEV)
	touch $@

# `make lock`: the lock made again from setup.py's ranges, every pin kept that still satisfies
# them; `make lock UPGRADE=1` moves every package to the newest version they allow. Then run
# `make test`, and `python -m tests.reproduction --write` if the numbers moved (docs/rundirs.md).
lock:
	test -d $(VENV) || $(PYTHON) -m venv $(VENV)
	$(PIP) install --quiet "$(PIP_TOOLS)"
	$(PIP_COMPILE) $(if $(UPGRADE),--upgrade) --extra dev -c $(LOCK_CONSTRAINTS) \
		-o $(LOCK_DEV) setup.py
	$(PIP_COMPILE) -c $(LOCK_DEV) -o $(LOCK) setup.py

# `make demo`: co-design of MorphHopper-v1 on a small budget, with a progress bar and a summary.
demo: $(VENV)/.installed
	$(PY) -m codesign.cli train MorphHopper-v1 --out $(DEMO_OUT) --pictures $(DEMO_ARGS)
	mkdir -p runs && ln -sfn $(abspath $(DEMO_OUT)) runs/demo  # the notebook's default RUN_DIR

# `make policy`: the universal policy that the demo starts from (codesign/policies), trained again
# by its committed command (about 10 min on 2 cores; a killed one continues) and shipped into the
# package.
POLICY_OUT ?= runs/universal-hopper
policy: $(VENV)/.installed
	$(PY) -m codesign.policies make MorphHopper-v1 --out $(POLICY_OUT)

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
