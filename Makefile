# peri-unsat: one entry point for set-up, build, main job and tests.
#   make run    build everything in a fresh clone and run the main job (the bar scene)
#   make test   build everything and run the whole test suite
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
JOBS   ?= 2

.PHONY: all venv build run smoke test bench clean

all: build

$(STAMP): requirements.txt pyproject.toml
	python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r requirements.txt
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	touch $@

venv: $(STAMP)

build: venv
	cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DPERI_UNSAT_VENV=$(CURDIR)/$(VENV) > /dev/null
	cmake --build build -j $(JOBS)

run: build
	$(PY) -m pydriver run inputs/bar.toml -o runs/bar

smoke: build
	cd inputs && ../$(VENV)/bin/lmp -in smoke.in -log ../build/smoke.log

test: build
	$(VENV)/bin/pytest -q -ra

bench: build
	$(PY) benchmarks/bench_force.py

clean:
	rm -rf build
