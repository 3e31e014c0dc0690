# The README's two commands: `make run` and `make test`. Each sets everything up on a fresh
# machine (Debian packages as root, a .venv, the Python packages) and is a quick check when
# already set up.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.aobench-installed

.PHONY: setup system chromium run test lint bench clean

setup: system $(STAMP)
	@# byte code written ahead: where PYTHONDONTWRITEBYTECODE is set (as on this project's machines)
	@# every process would compile aobench's modules again, about 0.15 s of a cached rerun
	@$(BIN)/python -m compileall -q aobench methods

system:
	@tools/install-system-packages.sh

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[dev,ray]'
	@touch $@

run: setup
	$(BIN)/aobench run experiments/default.yaml

lint: setup
	$(BIN)/ruff check .
	@# the configuration (files, third-party packages without types) is pyproject.toml's [tool.mypy]
	$(BIN)/mypy

chromium:
	@tools/install-chromium.sh

test: lint chromium
	$(BIN)/python -m pytest -q
	$(BIN)/aobench stress --quick --out results/stress-quick

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .ruff_cache

bench: setup
	$(BIN)/python benchmarks/bench_reference.py
	$(BIN)/python benchmarks/bench_methods.py
	$(BIN)/python benchmarks/bench_runner.py
	$(BIN)/python benchmarks/bench_report.py
	$(BIN)/python benchmarks/bench_ray.py
