# Every target does its own set-up: a local virtual environment with the package and its test extras.
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: venv scan demo test lint docs bench bench-combine bench-pool bench-tree bench-symbolic bench-compile bench-memory bench-homogenize bench-response bench-packings bench-disk studies studies-fast clean

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[test,dem]'
	@touch $(STAMP)

venv: $(STAMP)

## Main job: the default stability scan with its plots.
scan: $(STAMP)
	$(BIN)/rgflow scan

demo: $(STAMP)
	$(BIN)/rgflow demo

## The whole test suite (what CI runs): lint, the reference built with warnings as errors, tests
## (one worker per core, each test file in one worker: pytest-xdist).
test: $(STAMP)
	$(BIN)/ruff check rgflow symbolic tests benchmarks studies
	$(BIN)/sphinx-build -W -q -b html docs/reference build/reference
	$(BIN)/python -m pytest -q -n auto --dist loadfile

## The API and command-line reference (HTML in build/reference).
docs: $(STAMP)
	$(BIN)/sphinx-build -W -q -b html docs/reference build/reference

lint: $(STAMP)
	$(BIN)/ruff check rgflow symbolic tests benchmarks studies

## Benchmarks (by hand; figures are ratios against baselines measured in the same run).
bench: bench-combine bench-pool bench-tree bench-symbolic bench-compile

bench-combine: $(STAMP)
	cd benchmarks && ../$(BIN)/python bench_combine.py

bench-pool: $(STAMP)
	cd benchmarks && ../$(BIN)/python bench_pool.py

bench-tree: $(STAMP)
	cd benchmarks && ../$(BIN)/python bench_tree.py

bench-symbolic: $(STAMP)
	$(BIN)/python benchmarks/bench_symbolic.py

bench-compile: $(STAMP)
	$(BIN)/python benchmarks/bench_compile.py --rounds 2

bench-homogenize: $(STAMP)
	$(BIN)/python benchmarks/bench_homogenize.py --big

bench-response: $(STAMP)
	$(BIN)/python benchmarks/bench_response.py

bench-packings: $(STAMP)
	$(BIN)/python benchmarks/bench_packings.py

bench-disk: $(STAMP)
	nice -n 10 $(BIN)/python benchmarks/bench_disk.py --preset default --cold

bench-memory: $(STAMP)
	$(BIN)/python benchmarks/bench_memory.py 2 10000000
	$(BIN)/python benchmarks/bench_memory.py 3 2000000

## Committed study results and studies/CLAIMS.md (about 2 hours on 2 cores: trust_calibration alone takes 47 minutes).
studies: $(STAMP)
	$(BIN)/python studies/run_all.py --full

## Fast mode into a scratch folder (what CI checks, about 5 minutes).
studies-fast: $(STAMP)
	$(BIN)/python studies/run_all.py --fast --out /tmp/rgflow-studies

clean:
	rm -rf $(VENV) build *.egg-info
