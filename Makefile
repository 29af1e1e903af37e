# One entry point for people and CI. `make run` sets everything up and runs the main job;
# `make test` sets up and runs the test suite (what .ci/run calls).
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: setup run test test-slow lint bench regress-update

$(STAMP): pyproject.toml
	python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	# torch first and pinned: pip takes the local CPU build; unpinned would pull CUDA.
	$(PY) -m pip install -q torch==2.13.0
	$(PY) -m pip install -q -e '.[dev]'
	touch $(STAMP)

setup: $(STAMP)

run: setup
	$(VENV)/bin/exosim run

# The closed-loop regression gate (scenarios/ci/, about a minute on 2 cores), then the suite;
# pytest's summary is the last line CI sees.
test: setup
	$(VENV)/bin/exosim regress
	$(PY) -m pytest -q -m "not slow"

test-slow: setup
	$(PY) -m pytest -q -m slow

lint: setup
	$(VENV)/bin/ruff check . && $(VENV)/bin/ruff format --check .

bench: setup
	$(PY) bench/run_all.py

regress-update: setup
	$(VENV)/bin/exosim regress --update
