# cosot: `make demo` runs the main job, `make test` the test suite, `make validate` the
# validation suite (runs/validate/index.html). They set up
# everything they need (a virtual environment in .venv, the FMUs in fmus/build).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
INSTALLED := $(VENV)/.installed

.PHONY: all install build demo test bench validate clean distclean fmi-sim

all: demo

$(INSTALLED): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@

install: $(INSTALLED)

build: $(INSTALLED)
	$(BIN)/python -m compileall -q cosot models fmus orchestrator reports  # bytecode, so a command starts without compiling cosot
	$(BIN)/cosot build

demo: build
	$(BIN)/cosot demo --out runs/fmpy
	$(BIN)/cosot run configs/walk_forward.toml --out runs/walk_forward --force  # --force: make demo again replaces the last run

# fmi-sim, the pure-Rust FMI importer of tests/test_importers.py, by `cargo install` into cargo's bin folder
# ($(CARGO_HOME)/bin, where a later clone on the same machine finds it): the first time 20 min on a busy
# 2-core machine (9 min of CPU), a no-op after that; its fmi-sys crate runs bindgen, which needs libclang
# (.ci/run installs libclang-dev)
FMI_SIM_VERSION := 0.7.0
CARGO_HOME ?= $(HOME)/.cargo
CARGO ?= $(shell command -v cargo 2>/dev/null || echo $(CARGO_HOME)/bin/cargo)

fmi-sim:
	$(CARGO) install --quiet fmi-sim --version $(FMI_SIM_VERSION) --locked

test: build fmi-sim
	$(BIN)/python -m pytest -q

validate: build
	$(BIN)/cosot validate --out runs/validate

bench: build
	$(BIN)/python -m pip install --quiet cmeel-eigen==3.4.1
	$(BIN)/python benchmarks/run.py

clean:
	rm -rf fmus/build runs benchmarks/out

distclean: clean
	rm -rf $(VENV) *.egg-info
