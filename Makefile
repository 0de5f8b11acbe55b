# xembody: two commands to know, `make demo` and `make test`. Everything runs inside .venv.
SHELL := /bin/bash
PYTHON_BOOT ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.install-stamp
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl
export TF_CPP_MIN_LOG_LEVEL ?= 2
PYTEST_ARGS ?=

.PHONY: install demo test pytest lint format typecheck bench clean

install: $(STAMP)

# Reinstalls when pyproject.toml or constraints.txt change; does nothing when up to date.
$(STAMP): pyproject.toml constraints.txt
	@test -x $(PY) || $(PYTHON_BOOT) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade "pip>=24"
	$(PY) -m pip install --quiet -c constraints.txt -e ".[all,dev]"
	@touch $(STAMP)

demo: install
	$(VENV)/bin/xembody demo

lint: install
	$(VENV)/bin/ruff check xembody tests benchmarks tools
	$(VENV)/bin/ruff format --check xembody tests benchmarks tools
	$(VENV)/bin/lint-imports

format: install
	$(VENV)/bin/ruff format xembody tests benchmarks tools
	$(VENV)/bin/ruff check --fix xembody tests benchmarks tools

typecheck: install
	$(VENV)/bin/mypy

pytest: install
	$(PY) -m pytest -n 2 $(PYTEST_ARGS)

test: lint typecheck pytest

bench: install
	$(PY) -m benchmarks

clean:
	rm -rf $(VENV) build dist *.egg-info .mypy_cache .ruff_cache .pytest_cache .hypothesis
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
