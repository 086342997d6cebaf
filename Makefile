# Quick start: `make demo` and `make test`. Both create .venv and install what they need: the demo
# simulates and draws, so both install robotcal[all] (the core install is `pip install .`, docs/install.md).
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin

.PHONY: demo test test-fast test-studies test-all lint docs bench bench-venvs clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

# Stamp files so that `make` re-installs only when pyproject.toml changes.
$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[all]'
	touch $@

$(VENV)/.installed-test: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[all,test,dev]'
	touch $@ $(VENV)/.installed

$(VENV)/.installed-docs: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[docs]'
	touch $@ $(VENV)/.installed

demo: $(VENV)/.installed
	$(BIN)/robotcal demo

# The tests run on every core (pytest-xdist; tests/conftest.py keeps the tests of one file on one
# worker). `make test` (what CI runs) leaves out the studies marked `study` (Monte Carlo coverage, many
# seeds, fault injection: `make test-studies`, or `make test-all` for everything); `make test-fast`, the
# inner loop, also leaves out the tests marked `slow` (over a second; every pipeline and study is slow).
PYTEST := $(BIN)/python -m pytest -n auto --durations=15

test: $(VENV)/.installed-test
	$(PYTEST) -m "not study"

test-fast: $(VENV)/.installed-test
	$(PYTEST) -m "not slow"

test-studies: $(VENV)/.installed-test
	$(PYTEST) -m study

test-all: $(VENV)/.installed-test
	$(PYTEST)

# What CI checks before the tests: lint, format and types (versions pinned in the `dev` extra).
lint: $(VENV)/.installed-test
	$(BIN)/ruff check src tests bench tools
	$(BIN)/ruff format --check src tests bench tools
	$(BIN)/mypy

# The documentation site (mkdocs.yml) into site/, warnings as errors (versions pinned in the `docs` extra).
docs: $(VENV)/.installed-docs
	$(BIN)/mkdocs build --strict --site-dir site

# The anchors of bench/identify_bench.py and bench/kinematics_bench.py in their own environments (their pins
# clash with ours: pybotics needs numpy < 2); `make bench` uses them when they are there.
bench-venvs: bench/.venv-pin/.installed bench/.venv-pybotics/.installed

bench/.venv-pin/.installed: pyproject.toml
	$(PYTHON) -m venv bench/.venv-pin
	bench/.venv-pin/bin/python -m pip install --quiet -e . 'pin==4.1.0'
	touch $@

bench/.venv-pybotics/.installed: pyproject.toml
	$(PYTHON) -m venv bench/.venv-pybotics
	bench/.venv-pybotics/bin/python -m pip install --quiet -e . 'numpy<2' 'pybotics==3.1.2'
	touch $@

ANCHORS := bench/.venv-pin bench/.venv-pybotics

bench: $(VENV)/.installed
	$(BIN)/python bench/identify_bench.py
	$(BIN)/python bench/kinematics_bench.py
	$(BIN)/python bench/sim_bench.py
	@for v in $(ANCHORS); do if [ -x $$v/bin/python ]; then \
	  $$v/bin/python bench/identify_bench.py --poses 100,1000 --loop-max $$( [ $$v = bench/.venv-pin ] && echo 1000 || echo 100 ); \
	  if [ $$v = bench/.venv-pin ]; then $$v/bin/python bench/kinematics_bench.py; fi; \
	else echo "$$v absent: make bench-venvs creates it (the Pinocchio and pybotics anchors)"; fi; done
	$(BIN)/python bench/run.py
	$(BIN)/python bench/noise_study.py
	$(BIN)/python bench/pose_design_study.py
	$(BIN)/python bench/robust_study.py
	$(BIN)/python bench/auto_study.py --compare
	$(BIN)/python bench/auto_bench.py
	$(BIN)/python bench/csv_bench.py
	$(BIN)/python bench/measurement_study.py
	$(BIN)/python bench/threads_bench.py
	$(BIN)/python bench/startup_bench.py
	$(BIN)/python bench/statics_bench.py
	$(BIN)/python bench/scale_bench.py
	$(BIN)/python bench/prior_speed.py
	$(BIN)/python bench/prior_study.py --seeds 50
	$(BIN)/python bench/prior_errors_study.py --errors 3,3 --seeds 30
	$(BIN)/python bench/prior_errors_study.py --errors 1,1 --seeds 30
	$(BIN)/python bench/prior_errors_study.py --errors 3,10 --poses 40 --seeds 20
	$(BIN)/python bench/interval_study.py --trials 400 --all
	@# Pinocchio is optional: a failure of the benchmark itself still fails `make bench`.
	if $(BIN)/python -c 'import pinocchio' 2>/dev/null; then $(BIN)/python bench/pinocchio_bench.py; \
	else echo "pinocchio not installed: pip install -e '.[bench]' for bench/pinocchio_bench.py"; fi
	@# The real TX40 log (docs/dynamics.md, "A real arm's log") runs only when its public files are given.
	if [ -n "$(TX40_DATA)" ]; then $(BIN)/python bench/tx40_real_log.py --data "$(TX40_DATA)"; \
	else echo "TX40_DATA unset: make bench TX40_DATA=DIR runs bench/tx40_real_log.py on the public TX40 log"; fi

clean:
	rm -rf $(VENV) results build site *.egg-info src/*.egg-info
