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

# the main job: the quickstart study into studies/quickstart.h5, its summary, and its feasibility map
# (the demo's own outputs are replaced on each run)
demo: $(STAMP)
	$(VENV)/bin/swg run studies/quickstart.toml --overwrite
	$(VENV)/bin/swg info studies/quickstart.h5
	$(VENV)/bin/swg plot feasibility studies/quickstart.h5 --w0 0.2 --margin 2 --mark 0.3,0.7 \
	    -o studies/quickstart-feasibility.png --overwrite

# on two processes (pytest-xdist), a test file to a process: a file's fixtures (the kernels' builds) once
test: $(STAMP)
	$(VENV)/bin/python -m pytest -q -n 2 --dist loadfile tests

bench: $(STAMP)
	$(VENV)/bin/python benchmarks/kernels_speed.py

.PHONY: setup demo test bench
