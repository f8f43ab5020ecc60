# Quick start: `make demo` runs the main job on a bundled example, `make test` runs the tests.
# Both create a local virtual environment (.venv) on first use; `make test` also runs mypy
# on the public API ([tool.mypy] in pyproject.toml).
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python

.PHONY: demo test bench clean

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $@

demo: $(VENV)/.installed
	$(PY) -m tsplines.demo

test: $(VENV)/.installed
	$(PY) -m ruff check src
	$(PY) -m mypy
	$(PY) -m pytest -q

bench: $(VENV)/.installed
	$(PY) -m pip install --quiet -e '.[bench]'
	$(PY) bench/run_all.py

clean:
	rm -rf $(VENV) build src/*.egg-info .pytest_cache .hypothesis .mypy_cache
