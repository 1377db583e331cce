# tallow — set-up, demo, tests and benchmarks. `make help` lists the targets.
PYTHON ?= python3
VENV   ?= .venv
DEMO_SHOT ?= shots/candle.toml
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
APT_PACKAGES := libegl1 libegl-mesa0 libgl1-mesa-dri libgles2 libosmesa6 python3-openvdb

.PHONY: help setup system venv demo test test-fast lint format bench clean

help:
	@echo "make demo   - set up (first time) and run the default shot end to end -> out/<shot>/"
	@echo "make test   - set up (first time) and run the whole test suite"
	@echo "make lint   - ruff check, ruff format --check, import contracts"
	@echo "make format - ruff format and the safe ruff fixes"
	@echo "make test-fast - unit and architecture tests (under 3 minutes)"
	@echo "make bench  - solver benchmark (tables + plots in out/bench/)"
	@echo "make setup  - system packages (when root on Debian) + virtual environment"

setup: system venv

# Debian system packages: Mesa EGL/OSMesa for headless GL, python3-openvdb for VDB export.
system:
	@if [ "$$(id -u)" = "0" ] && command -v apt-get >/dev/null; then \
	  missing=""; for p in $(APT_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	  if [ -n "$$missing" ]; then echo "apt-get install$$missing"; \
	    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $$missing) >/dev/null; \
	  fi; \
	else echo "not root or not Debian: install $(APT_PACKAGES) yourself"; fi

venv: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[dev]'
	@touch $(STAMP)

demo: setup
	$(VENV)/bin/tallow run $(DEMO_SHOT) --overwrite

test: setup
	$(PY) -m pytest -q --durations=25

test-fast: setup
	$(PY) -m pytest -q -m "not slow" tests/unit tests/hostile tests/batch tests/test_architecture.py

lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/lint-imports

format: setup
	$(VENV)/bin/ruff check --fix .
	$(VENV)/bin/ruff format .

bench: setup
	$(VENV)/bin/tallow bench solver

clean:
	rm -rf $(VENV) out .pytest_cache .hypothesis
