# Two commands on a fresh machine: `make demo` (the paper case, outputs under renders/)
# and `make test`. Each creates the virtual environment it needs.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test bench models clean

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
	touch $(STAMP)

demo: $(STAMP)
	MPLBACKEND=Agg $(BIN)/mcdpr paper

test: $(STAMP)
	MPLBACKEND=Agg $(BIN)/python -m pytest -q -n 2

bench: $(STAMP)
	for b in benchmarks/bench_*.py; do $(BIN)/python $$b || exit 1; done

models: $(STAMP)
	$(BIN)/mcdpr models

clean:
	rm -rf $(VENV) renders/*
