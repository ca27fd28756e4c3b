# shapeform: `make demo` and `make test` do all the set-up themselves (a .venv here).
PYTHON ?= python3
VENV ?= .venv
BIN = $(VENV)/bin
STAMP = $(VENV)/.installed-stamp

# Python keeps compiled modules (.pyc) even where the environment says not to
# (PYTHONDONTWRITEBYTECODE=1, as on this machine): the test suite starts dozens of Python
# processes (pytest-xdist, process pools, Ray workers, the CLI in subprocesses), and each
# would otherwise compile again every module it imports. So the install need not
# byte-compile every installed file (pip --no-compile): a module is compiled, once, when
# it is first imported
export PYTHONDONTWRITEBYTECODE :=

.PHONY: demo test check test-slow fuzz bench lint clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet --no-compile -e '.[dev,ray]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/shapeform demo

# CI: every tier but slow, hypothesis derandomised (tests/conftest.py's tiers and profiles),
# on TEST_WORKERS pytest-xdist processes that steal tests from each other when idle (a
# module fixture is built on each process that runs one of its tests: cheaper here than
# one process idling while the other finishes a long module); TEST_WORKERS=0 runs it in
# this process
TEST_WORKERS ?= 2
test: $(STAMP)
	HYPOTHESIS_PROFILE=ci $(BIN)/pytest -n $(TEST_WORKERS) --dist worksteal

# the edit-test loop: the unit tier only, on the same TEST_WORKERS processes
check: $(STAMP)
	HYPOTHESIS_PROFILE=dev $(BIN)/pytest -m unit -q -n $(TEST_WORKERS) --dist worksteal

test-slow: $(STAMP)
	$(BIN)/pytest -m slow

# the bad-input suite at nightly size: every property at FUZZ_EXAMPLES generated cases,
# plus the subprocess cases (signals, huge evaluations, concurrency); prints the count
FUZZ_EXAMPLES ?= 450
fuzz: $(STAMP)
	SHAPEFORM_FUZZ_EXAMPLES=$(FUZZ_EXAMPLES) $(BIN)/pytest -m 'fuzz or not slow' tests/test_bad_input.py

bench: $(STAMP)
	$(BIN)/python -m benchmarks rollout

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks

clean:
	rm -rf $(VENV) build dist src/*.egg-info

# POGEMA, the peer in benchmarks/peers.py, in a virtualenv of its own (it pins gymnasium
# 0.28.1); inside .venv/ so that git ignores it and `make clean` removes it
POGEMA_VENV ?= $(VENV)/pogema
.PHONY: peers-venv
peers-venv: $(POGEMA_VENV)/.installed-stamp

$(POGEMA_VENV)/.installed-stamp:
	$(PYTHON) -m venv $(POGEMA_VENV)
	$(POGEMA_VENV)/bin/python -m pip install --quiet --upgrade pip
	$(POGEMA_VENV)/bin/python -m pip install --quiet 'pogema==1.4.*'
	touch $@

# The deep-RL libraries of examples/ and benchmarks/deeprl.py (Stable-Baselines3 through
# SuperSuit, PufferLib, RLlib) in a virtualenv of their own, so that the core install stays
# light; inside .venv/ so that git ignores it and `make clean` removes it. torch is pinned to
# the CPU build (2.13.0, the release this machine's wheel cache holds); pufferlib-core pins a
# CUDA torch 2.9.0, so it goes in without its dependencies and they are listed by hand (its C
# extension, built for that torch, is optional: its package imports without it)
DEEPRL_VENV ?= $(VENV)/deeprl
DEEPRL_TORCH ?= torch==2.13.0
.PHONY: deeprl-venv
deeprl-venv: $(DEEPRL_VENV)/.installed-stamp

$(DEEPRL_VENV)/.installed-stamp: pyproject.toml
	$(PYTHON) -m venv $(DEEPRL_VENV)
	$(DEEPRL_VENV)/bin/python -m pip install --quiet --upgrade pip
	$(DEEPRL_VENV)/bin/python -m pip install --quiet '$(DEEPRL_TORCH)'
	$(DEEPRL_VENV)/bin/python -m pip install --quiet '$(DEEPRL_TORCH)' \
	    'stable-baselines3==2.9.*' 'supersuit==3.11.*' 'ray[rllib]>=2.9,<3' -e .
	$(DEEPRL_VENV)/bin/python -m pip install --quiet --no-deps 'pufferlib-core==3.0.23'
	$(DEEPRL_VENV)/bin/python -m pip install --quiet '$(DEEPRL_TORCH)' psutil rich rich-argparse
	touch $@
