# intuphys: every target first brings the environment up (scripts/setup.sh:
# .venv from requirements.txt, the CMake-path fix, colcon build), skipping what
# is already done. Commands run with scripts/env.sh sourced: the venv, the
# workspace overlay, and DDS discovery kept on this host.
SHELL := /bin/bash
ENV := . scripts/env.sh &&
# Extra options, e.g. make run ARGS="--scene six_objects --actions 75 --seed 3"
ARGS ?=

.PHONY: help setup run test test-fast lint bench soak bench-transfer clean reproduce train-offline docs figures
help:
	@echo "make run    - the main job (see README)"
	@echo "make test   - ruff, then every test (unit, node, end to end): what CI runs"
	@echo "make test-fast - the unit and single-node tests (not the slow ones: graph runs, benchmarks), for the edit loop"
	@echo "make lint   - ruff check (pyproject.toml)"
	@echo "make bench  - benchmark scripts (print figures; slow: several minutes each)"
	@echo "make soak [ARGS=...] - 20,000-interaction graph run, RSS of every node sampled (docs/bench/soak.json)"
	@echo "make bench-transfer [ARGS=--quick] - generalization benchmark of the predictor (docs/bench/transfer.json)"
	@echo "make reproduce [ARGS=--quick] - the paper's tables and figures into reports/<date>/"
	@echo "make train-offline ARGS=\"--bag runs/<run>/recording --out predictor.pt\" - predictor from MCAP"
	@echo "make docs   - the documentation site into docs/_build/html (Sphinx, warnings as errors)"
	@echo "make figures - regenerate the generated blocks of README.md and docs/ from their artefacts"
	@echo "make setup  - only bring the environment up"
	@echo "make clean  - remove .venv and the colcon build"

setup:
	@bash scripts/setup.sh

run: setup
	@$(ENV) python -m intuphys_agent.experiment $(ARGS)

# ruff first: a lint finding fails in a second, before the ten minutes of tests.
test: setup
	@$(ENV) ruff check && python -m pytest tests

# The edit loop: every test not marked slow (pytest.ini says which are), a few minutes.
test-fast: setup
	@$(ENV) python -m pytest tests -m "not slow"

lint: setup
	@$(ENV) ruff check

bench: setup
	@$(ENV) python benchmarks/bench_world.py
	@$(ENV) python benchmarks/bench_core.py
	@$(ENV) python benchmarks/bench_graph.py

# Not part of bench: half an hour or so on 2 vCPUs (ARGS="--max-interactions 300" for a quick look).
soak: setup
	@$(ENV) python benchmarks/bench_soak.py $(ARGS)

# Not part of bench either: about 25 minutes on 2 vCPUs (ARGS=--quick: a few minutes).
bench-transfer: setup
	@$(ENV) python benchmarks/bench_transfer.py $(ARGS)

reproduce: setup
	@$(ENV) python scripts/reproduce.py $(ARGS)

train-offline: setup
	@$(ENV) python -m intuphys_agent.offline $(ARGS)

# Sphinx + MyST (docs/conf.py); the ROS reference is generated from the nodes at every build
# (docs/_ext/rosref.py). -W: any warning fails the build; --keep-going: all of them are listed first.
docs: setup
	@$(ENV) start=$$(date +%s.%N) && sphinx-build -W --keep-going -q -b html docs docs/_build/html \
	  && echo "docs: docs/_build/html/index.html ($$(python -c "print(round($$(date +%s.%N) - $$start, 1))") s)"

figures: setup
	@$(ENV) python scripts/docs_figures.py

clean:
	rm -rf .venv ros_ws/build ros_ws/install ros_ws/log ros_ws/.intuphys-build
