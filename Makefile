# Two entry points (README): `make demo` runs the main job on the bundled data,
# `make test` runs the whole test suite.  Both create .venv and install everything first.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
OUT    ?= out/demo

.PHONY: venv demo test lint bench clean
venv: $(STAMP)

$(STAMP): requirements.txt setup.py setup.cfg package.xml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -r requirements.txt
	$(PY) -m pip install -q --no-deps --no-build-isolation -e .
	touch $(STAMP)

demo: $(STAMP)
	rm -rf $(OUT)
	$(PY) -m double_integrator_ros replay bags/ansfl_quadrotor/horizontal_path11 --out $(OUT)

test: $(STAMP)
	$(PY) -m pytest

lint: $(STAMP)
	$(PY) -m ruff check double_integrator_ros test bench

bench: $(STAMP)
	$(PY) bench/core.py

clean:
	rm -rf $(VENV) build install log out .pytest_cache
