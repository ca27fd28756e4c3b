# shapeform: `make demo` and `make test` do all the set-up themselves (a .venv here).
PYTHON ?= python3
VENV ?= .venv
BIN = $(VENV)/bin
STAMP = $(VENV)/.installed-stamp

.PHONY: demo test check test-slow fuzz bench lint clean

# --no-compile: modules are byte-compiled as they are first imported, not all of ray's at
# install (a quarter of the venv's set-up time, measured)
$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet --no-compile -e '.[dev,ray]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/shapeform demo

# CI: every tier but slow, hypothesis derandomised (tests/conftest.py's tiers and profiles),
# on TEST_WORKERS pytest-xdist processes, a test file to a process (its module fixtures
# built once); TEST_WORKERS=0 runs it in this process
TEST_WORKERS ?= 2
test: $(STAMP)
	HYPOTHESIS_PROFILE=ci $(BIN)/pytest -n $(TEST_WORKERS) --dist loadfile

# the edit-test loop: the unit tier only
check: $(STAMP)
	HYPOTHESIS_PROFILE=dev $(BIN)/pytest -m unit -q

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
