# splinesynth: every target that needs the virtual environment depends on it, so on a bare machine
# `make synth` or `make test` alone does the whole set-up.
SHELL := bash
.SHELLFLAGS := -eu -o pipefail -c
.DEFAULT_GOAL := help
MAKEFLAGS += --warn-undefined-variables --no-builtin-rules

PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
BENCH_STAMP := $(VENV)/.bench
IN ?= data/paper/fig09.dxf
OUT ?= out/$(basename $(notdir $(IN))).dxf
ARGS ?=
RUN ?= out/fig09.rrd
DIR ?= data/designs
BATCH_OUT ?= out/batch

.PHONY: help setup synth view batch lint test test-fast test-clients fuzz bench clean

help: ## list the targets
	@grep -hE '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | awk 'BEGIN {FS = ":.*## "} {printf "  make %-10s %s\n", $$1, $$2}'

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	$(BIN)/python -m compileall -q splinesynth  # bytecode even where PYTHONDONTWRITEBYTECODE is set (README: Developing)
	touch $@

$(BENCH_STAMP): $(STAMP) pyproject.toml
	$(BIN)/python -m pip install --quiet -e '.[dev,bench]'
	touch $@

setup: $(STAMP) ## create .venv, install splinesynth with the dev extra, compile the numba kernels once (2D, 3D)
	$(BIN)/python -m splinesynth.cli.progress

synth: $(STAMP) ## synthesize a curve: make synth IN=part.dxf OUT=curve.dxf (default: data/paper/fig09.dxf)
	$(BIN)/splinesynth synth $(IN) -o $(OUT) $(ARGS)

view: $(STAMP) ## open a run log: make view RUN=out/fig09.rrd
	$(BIN)/splinesynth view $(RUN)

# OUT given on the command line (or in the environment) names the batch's folder; synth's default does not
batch: $(STAMP) ## synthesize a folder of designs: make batch DIR=designs OUT=results (default: data/designs, out/batch)
	$(BIN)/splinesynth batch $(DIR) -o $(if $(filter file,$(origin OUT)),$(BATCH_OUT),$(OUT)) $(ARGS)

lint: $(STAMP) ## ruff (lint and format check) over the repository, mypy over the package
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy

test: $(STAMP) ## run the test suite
	$(BIN)/python -m pytest -q

test-fast: $(STAMP) ## the quick half of the tests (not marked slow, corpus or subprocess): under a minute
	$(BIN)/python -m pytest -q -m "not (slow or corpus or subprocess)"

# the clients our outputs are opened in (Debian packages); installed once, skipped when present
CLIENT_PACKAGES := freecad librecad chromium
SUDO := $(if $(filter 0,$(shell id -u)),,sudo)

test-clients: $(STAMP) ## install FreeCAD, LibreCAD and Chromium (apt, once) and open our STEP, DXF and report in them
	@if ! command -v freecadcmd >/dev/null || ! command -v librecad >/dev/null || ! command -v chromium >/dev/null; then \
		$(SUDO) apt-get update -q && \
		$(SUDO) env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends $(CLIENT_PACKAGES); \
	fi
	$(BIN)/python -m pytest -q -m clients tests/integration/test_clients.py

fuzz: $(STAMP) ## fuzz the readers longer (FUZZ_EXAMPLES=5000 per test) and report the inputs tried
	FUZZ_EXAMPLES=$${FUZZ_EXAMPLES:-5000} $(BIN)/python -m pytest -q tests/fuzz

bench: $(BENCH_STAMP) ## run the benchmarks and print their tables
	$(BIN)/python benchmarks/paper_table1.py
	$(BIN)/python benchmarks/runlog_overhead.py
	$(BIN)/python benchmarks/overhead.py --batch --batch-repeat 5 --designs-repeat 12 --real-repeat 3 --repeat 5 --cli-repeat 3
	$(BIN)/python benchmarks/improvements.py
	$(BIN)/python benchmarks/scaling.py
	$(BIN)/python benchmarks/peers.py
	$(BIN)/python benchmarks/whole_process.py
	$(BIN)/python benchmarks/batch_throughput.py
	$(BIN)/python benchmarks/solids.py
	$(BIN)/python benchmarks/route_quality.py
	$(BIN)/python benchmarks/peers_routes.py --peer-seeds 3 --budget-cap 8
	$(BIN)/python benchmarks/scale_table.py

clean: ## remove the virtual environment, outputs and caches
	rm -rf $(VENV) out .pytest_cache .hypothesis build *.egg-info
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
