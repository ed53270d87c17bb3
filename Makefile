# The two commands of the README's quick start. Each does its own set-up on a fresh machine:
#   make run   - the service (REST API + 3D scene) on the shipped default scenario; prints the URL(s)
#   make test  - lint + the whole test suite (installs Debian's chromium for the browser tests)
SHELL := /bin/bash
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.fleetplan-installed
SCENARIO ?= crossing

.PHONY: run test lint bench install chromium clean

$(PY):
	$(PYTHON) -m venv $(VENV)

$(STAMP): pyproject.toml | $(PY)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev,dask]'
	@echo "fleetplan: compiling planners, first install only (a minute or two; later starts load them from numba's cache)"
	$(PY) -m planner.warmup
	touch $(STAMP)

install: $(STAMP)

chromium:
	@if [ ! -x /usr/bin/chromium ]; then \
		echo "installing Debian's chromium for the browser tests"; \
		SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
		$$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq chromium >/dev/null; \
	fi

run: $(STAMP)
	$(VENV)/bin/fleetplan serve --scenario $(SCENARIO)

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/pyright

test: $(STAMP) chromium lint
	$(VENV)/bin/python -m pytest -q

bench: $(STAMP)
	$(PY) benchmarks/bench_dstar.py
	$(PY) benchmarks/bench_coordination.py
	$(PY) benchmarks/bench_prioritized.py
	$(PY) benchmarks/bench_viz.py
	$(PY) benchmarks/bench_service.py
	$(PY) benchmarks/bench_validate.py

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache .hypothesis
