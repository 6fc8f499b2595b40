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

.PHONY: help setup synth view batch test fuzz bench clean

help: ## list the targets
	@grep -hE '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | awk 'BEGIN {FS = ":.*## "} {printf "  make %-8s %s\n", $$1, $$2}'

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $@

$(BENCH_STAMP): $(STAMP) pyproject.toml
	$(BIN)/python -m pip install --quiet -e '.[dev,bench]'
	touch $@

setup: $(STAMP) ## create .venv and install splinesynth with the dev extra

synth: $(STAMP) ## synthesize a curve: make synth IN=part.dxf OUT=curve.dxf (default: data/paper/fig09.dxf)
	$(BIN)/splinesynth synth $(IN) -o $(OUT) $(ARGS)

view: $(STAMP) ## open a run log: make view RUN=out/fig09.rrd
	$(BIN)/splinesynth view $(RUN)

# OUT given on the command line (or in the environment) names the batch's folder; synth's default does not
batch: $(STAMP) ## synthesize a folder of designs: make batch DIR=designs OUT=results (default: data/designs, out/batch)
	$(BIN)/splinesynth batch $(DIR) -o $(if $(filter file,$(origin OUT)),$(BATCH_OUT),$(OUT)) $(ARGS)

test: $(STAMP) ## run the test suite
	$(BIN)/python -m pytest -q

fuzz: $(STAMP) ## fuzz the readers longer (FUZZ_EXAMPLES=5000 per test) and report the inputs tried
	FUZZ_EXAMPLES=$${FUZZ_EXAMPLES:-5000} $(BIN)/python -m pytest -q tests/fuzz

bench: $(BENCH_STAMP) ## run the benchmarks and print their tables
	$(BIN)/python benchmarks/paper_table1.py
	$(BIN)/python benchmarks/runlog_overhead.py
	$(BIN)/python benchmarks/improvements.py
	$(BIN)/python benchmarks/scaling.py
	$(BIN)/python benchmarks/peers.py
	$(BIN)/python benchmarks/whole_process.py
	$(BIN)/python benchmarks/batch_throughput.py
	$(BIN)/python benchmarks/solids.py

clean: ## remove the virtual environment, outputs and caches
	rm -rf $(VENV) out .pytest_cache .hypothesis build *.egg-info
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
