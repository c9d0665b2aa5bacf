# quadtrack: `make demo` runs the main job, `make test` runs every test. Both set up .venv first.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp

.PHONY: venv fmus demo test lint bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

venv: $(STAMP)

fmus: venv
	$(BIN)/quadtrack build

demo: fmus
	$(BIN)/quadtrack reproduce --out out

lint: venv
	$(BIN)/ruff check .

test: venv lint
	$(BIN)/python -m pytest

bench: fmus
	$(BIN)/python -m quadtrack.orchestration.bench

clean:
	rm -rf fmus/build out .pytest_cache
