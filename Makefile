# Two entry points: `make demo` and `make test`. Both bootstrap .venv from nothing.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test lint bench experiments clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[dev,viz]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/antnav demo

test: $(STAMP)
	$(BIN)/python -m ruff check .
	$(BIN)/python -m mypy
	$(BIN)/python -m pytest -q -n 3 --durations=15

lint: $(STAMP)
	$(BIN)/python -m ruff check .
	$(BIN)/python -m mypy
	$(BIN)/python -m ruff format --check .

bench: $(STAMP)
	$(BIN)/python -m benchmarks.aco_runtime

experiments: $(STAMP)
	$(BIN)/antnav experiment global --seeds 30 --out docs/experiments

clean:
	rm -rf $(VENV) .pytest_cache
