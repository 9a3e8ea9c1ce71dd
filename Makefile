# The two commands of the README: `make run` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test test-fast test-slow lint bench docs clean

# The tests run in parallel, one worker per core (at most 4: each holds its own CasADi
# and compile cache handles), whole files per worker so that module fixtures are shared.
PYTEST_PARALLEL ?= -n auto --maxprocesses=4 --dist loadfile

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[test]"
	touch $(STAMP)

## Solve the default problem; results and plots under results/.
run: $(STAMP)
	MPLBACKEND=Agg $(BIN)/pmplan solve problems/paper_min_force.toml --out results/paper_min_force --force

## The whole test suite: lint, the docs site, the fast tests, then the slow ones (what CI runs).
test: test-fast test-slow

## Lint, the docs site and the fast tests (about 5 minutes on 2 cores): the quick check while working.
test-fast: $(STAMP)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/ruff format --check src tests benchmarks
	$(BIN)/lint-imports
	$(BIN)/mypy
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --quiet
	MPLBACKEND=Agg $(BIN)/python -m pytest -q $(PYTEST_PARALLEL)

## The longer checks, marked `slow` (each holds a claim of the README or the docs).
test-slow: $(STAMP)
	MPLBACKEND=Agg $(BIN)/python -m pytest -q -m slow $(PYTEST_PARALLEL)

## The documentation site (mkdocs.yml) into site/; warnings are errors.
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict

bench: $(STAMP)
	for f in benchmarks/bench_*.py; do $(BIN)/python $$f || exit 1; done

clean:
	rm -rf $(VENV) results .pytest_cache site
