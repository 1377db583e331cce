# tallow — set-up, demo, tests and benchmarks. `make help` lists the targets.
PYTHON ?= python3
VENV   ?= .venv
DEMO_SHOT ?= shots/candle.toml
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
# Blender as a Python module, the USD client the suite imports stages with (tests/export/test_blender_client.py).
# Its own environment: the bpy wheel pins numpy<2, the project needs numpy>=2. bpy is built for CPython 3.11.
BLENDER_VENV ?= .venv-blender
BPY_VERSION  := 4.5.18
BLENDER_STAMP := $(BLENDER_VENV)/.installed
# the X11/GL client libraries the bpy wheel links against (it bundles the rest), even headless
BPY_APT_PACKAGES := libx11-6 libxext6 libxrender1 libxfixes3 libxi6 libxkbcommon0 libxt6 libsm6 libice6 libgl1
# headless Chromium (and a font for its text): the suite opens `tallow compare`'s HTML report in it
BROWSER_APT_PACKAGES := chromium fonts-liberation
APT_PACKAGES := libegl1 libegl-mesa0 libgl1-mesa-dri libgles2 libosmesa6 python3-openvdb $(BPY_APT_PACKAGES) $(BROWSER_APT_PACKAGES)

.PHONY: help setup system venv blender demo test test-fast lint format bench sheets clean

help:
	@echo "make demo   - set up (first time) and run the default shot end to end -> out/<shot>/"
	@echo "make test   - set up (first time) and run the whole test suite"
	@echo "make lint   - ruff check, ruff format --check, import contracts"
	@echo "make format - ruff format and the safe ruff fixes"
	@echo "make test-fast - unit, hostile-input and architecture tests (the inner loop)"
	@echo "make bench  - solver benchmark (tables + plots in out/bench/)"
	@echo "make sheets - run the hero shots (final profile) and copy their contact sheets to docs/images/ (the README's)"
	@echo "make setup  - system packages (when root on Debian) + virtual environment"
	@echo "make blender - Blender $(BPY_VERSION) as a Python module in $(BLENDER_VENV)/ (the USD client test)"

setup: system venv

# Debian system packages: Mesa EGL/OSMesa for headless GL (the renderer, and the VTK wheel's off-screen window
# in `tallow view`, which it opens at run time), python3-openvdb for VDB export, bpy's X11/GL libraries,
# Chromium for the compare report's browser test.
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

blender: $(BLENDER_STAMP)

$(BLENDER_STAMP):
	$(PYTHON) -m venv $(BLENDER_VENV)
	$(BLENDER_VENV)/bin/python -m pip install -q --upgrade pip
	$(BLENDER_VENV)/bin/python -m pip install -q bpy==$(BPY_VERSION)
	@touch $(BLENDER_STAMP)

demo: setup
	$(VENV)/bin/tallow run $(DEMO_SHOT) --overwrite

test: setup blender
	$(PY) -m pytest -q -n auto --dist loadscope --durations=40

test-fast: setup
	$(PY) -m pytest -q -n auto --dist loadscope -m "not slow" tests/unit tests/hostile tests/batch tests/test_architecture.py

lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/lint-imports

format: setup
	$(VENV)/bin/ruff check --fix .
	$(VENV)/bin/ruff format .

bench: setup
	$(VENV)/bin/tallow bench solver

# the README's contact sheets: each hero shot run end to end (simulate, render) at its final profile
SHEET_SHOTS ?= shots/candle.toml shots/wax_block_lamp.toml shots/wax_slope.toml shots/caramel_slump.toml
sheets: setup
	@mkdir -p docs/images
	@for shot in $(SHEET_SHOTS); do \
	  name=$$(basename $$shot .toml); \
	  $(VENV)/bin/tallow run $$shot --stages simulate,render --overwrite || exit 1; \
	  cp out/$$name/render/$$name.contact_sheet.png docs/images/$$name.contact_sheet.png; \
	done

clean:
	rm -rf $(VENV) $(BLENDER_VENV) out .pytest_cache .hypothesis
