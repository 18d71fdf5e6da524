# Two entry points: `make demo` and `make test`. Both bootstrap .venv on first use.
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
SYSTEM := $(VENV)/.system-packages

.PHONY: demo test bench clean

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	@touch $(STAMP)

$(SYSTEM): scripts/install-system-packages.sh | $(STAMP)
	@bash scripts/install-system-packages.sh && touch $(SYSTEM) || true

demo: $(STAMP)
	$(BIN)/python -m rnrnav.demo

test: $(STAMP) $(SYSTEM)
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_sessions.py

clean:
	rm -rf $(VENV) demo_output .pytest_cache
