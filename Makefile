# Two commands set everything up on a fresh machine:
#   make demo   creates .venv, installs the project, runs the main job on built-in data
#   make test   creates .venv, installs the project with its dev tools, runs the tests
#   make test-fast  the same without the tests marked slow
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin

.PHONY: demo test test-fast lint install clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

# the demo needs the package alone; the tests and lint need the dev tools and Dask too
$(VENV)/.installed-demo: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	touch $@

$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e ".[dev,record,dask]"
	touch $@ $(VENV)/.installed-demo

install: $(VENV)/.installed

demo: $(VENV)/.installed-demo
	$(BIN)/spot-bench run --methods spot,mog2,fd

# the tests run in two processes (pytest-xdist), one per core of the 2-core machine the
# suite is sized for; JOBS=1 runs them in this process alone
JOBS ?= 2
PYTEST_JOBS = $(if $(filter 1,$(JOBS)),-p no:xdist,-n $(JOBS))

test: install
	$(BIN)/python -m pytest $(PYTEST_JOBS)

# the edit-test loop: every test but those marked slow (under a minute on 2 idle cores)
test-fast: install
	$(BIN)/python -m pytest $(PYTEST_JOBS) -m "not slow" -q

lint: install
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy

clean:
	rm -rf $(VENV) build *.egg-info spot-results
