# selfprior-mj: `make run` (the main job) and `make test` (the test suite) set everything up first.
VENV ?= .venv
PY := $(VENV)/bin/python
export VENV

.PHONY: setup run test lint bench doctor

setup:
	scripts/setup.sh

run: setup
	$(PY) -m selfprior_mj video

test: setup
	$(PY) -m pytest

lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

bench: setup
	$(PY) benchmarks/env_speed.py
	$(PY) benchmarks/render_speed.py
	$(PY) benchmarks/discrete_speed.py
	$(PY) benchmarks/train_speed.py

doctor: setup
	$(PY) -m selfprior_mj doctor
