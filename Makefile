# selfprior-mj: `make run` (the main job) and `make test` (the test suite) set everything up first.
VENV ?= .venv
PY := $(VENV)/bin/python
export VENV

.PHONY: setup run babble test lint bench doctor

setup:
	scripts/setup.sh

# Train the cpu preset from scratch (runs/cpu-seed0), evaluate it (evaluation/ with the
# protocol of Fig. 8: eval.json, table.md, figures) and render its video with the EFE trace into
# videos/. Run again, it resumes.
RUN_DIR ?= runs/cpu-seed0
run: setup
	if [ -f $(RUN_DIR)/checkpoint.pt ]; then $(PY) train.py --resume $(RUN_DIR); \
	else $(PY) train.py --run-dir $(RUN_DIR); fi

# A motor-babbling episode with a sticker -> videos/random_policy.mp4 (seconds).
babble: setup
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
