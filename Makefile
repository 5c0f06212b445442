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
	MPLBACKEND=Agg $(BIN)/python -m mcdpr_sim.cli paper

test: $(STAMP)
	MPLBACKEND=Agg $(BIN)/python -m pytest -q -n 2

bench: $(STAMP)
	$(BIN)/python benchmarks/run_all.py

models: $(STAMP)
	$(BIN)/python -m mcdpr_sim.cli models

clean:
	rm -rf $(VENV) renders/*
