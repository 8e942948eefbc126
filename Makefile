# tractor-gym: one command to set up and run the main job, one to set up and run the tests.
#   make leaderboard   # venv + install + the leaderboard of the shipped agents on the test split
#                      # (--resume: a second make continues or re-reports the run in results/)
#   make test          # venv + install + the default test suite
#   make test-zoo      # + the zoo extra, then the rl-zoo3 route (tests marked zoo)
#   make test-clients  # + the clients extra, then torchrl and skrl on the vector env (marked clients)
#   make lint          # ruff, and the import contract of the floors (lint-imports, pyproject.toml)
# Override: PYTHON=python3.11  VENV=.venv  TORCH_SPEC="torch==2.13.0" (e.g. a CUDA build for a GPU box)
PYTHON ?= python3
VENV ?= .venv
TORCH_SPEC ?= torch==2.13.0
PIP = $(VENV)/bin/python -m pip
PY = $(VENV)/bin/python
LEADERBOARD_ARGS ?= --jobs 2 --resume
PYTEST_ARGS ?=

.PHONY: setup test test-slow test-ray test-zoo test-clients leaderboard demo lint bench clean

setup: $(VENV)/.tractor-gym-installed

$(VENV)/.tractor-gym-installed: pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(PIP) install --quiet --upgrade pip
	$(PIP) install --quiet $(TORCH_SPEC)  # unquoted: TORCH_SPEC may carry --index-url URL
	$(PIP) install --quiet -c constraints.txt -e ".[rl,render,dev]"
	touch $@

test: setup
	$(PY) -m pytest -n 2 $(PYTEST_ARGS)

test-slow: setup
	$(PY) -m pytest -m slow -p no:xdist $(PYTEST_ARGS)

test-ray: setup
	$(PIP) install --quiet -c constraints.txt -e ".[distributed]"
	$(PY) -m pytest -m ray -p no:xdist $(PYTEST_ARGS)

test-zoo: setup
	$(PIP) install --quiet -c constraints.txt -e ".[zoo]"
	$(PY) -m pytest -m zoo -p no:xdist $(PYTEST_ARGS)

# the installed torch is pinned for this install, so pip never replaces it (torchrl 0.15 needs
# torch >= 2.11: an older one is a conflict, not an upgrade)
test-clients: setup
	$(PIP) install --quiet -c constraints.txt -e ".[clients]" "torch==$$($(PY) -c 'import torch; print(torch.__version__)')"
	$(PY) -m pytest -m clients -p no:xdist $(PYTEST_ARGS)

leaderboard: setup
	$(PY) -m baselines.leaderboard $(LEADERBOARD_ARGS)

demo: setup
	$(VENV)/bin/tractor-gym demo

lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/lint-imports

bench: setup
	for b in benchmarks/bench_*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .hypothesis
