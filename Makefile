# Fresh machine: `make demo` sets everything up and runs the main job; `make test` runs the tests.
PY ?= python3
VENV := .venv
STAMP := $(VENV)/.installed

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(VENV)/bin/python -m pip install -q --upgrade pip
	$(VENV)/bin/python -m pip install -q -e '.[test]'
	bash .ci/ensure-opencl $(VENV)
	touch $(STAMP)

setup: $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/swg check --z-flex 200 --z-circ 202 --module 0.2 --x-flex 0.3 --x-circ 0.7 --w0 0.2 \
	    --curve demo-clearance-curve.csv --overwrite

test: $(STAMP)
	$(VENV)/bin/python -m pytest -q tests

bench: $(STAMP)
	$(VENV)/bin/python benchmarks/kernels_speed.py

.PHONY: setup demo test bench
