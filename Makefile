# fdi — every target bootstraps its own virtual environment on a fresh machine.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp
SPEC   ?= three_tank

.PHONY: demo test test-all reports bench lint docs setup clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	@# byte-compile the package once: with PYTHONDONTWRITEBYTECODE set, every fdi call would recompile ~100 modules
	$(BIN)/python -m compileall -q fdi_cli
	touch $(STAMP)

demo: $(STAMP)  ## design the bundled three-tank benchmark and write its report
	$(BIN)/fdi design $(SPEC) --out reports/$(SPEC)
	@echo "report written to reports/$(SPEC)/report.html (and report.md, result.json)"

FDI_SLOW_BUDGET ?= 0.5
export FDI_SLOW_BUDGET
# the suite runs on every core (pytest-xdist; loadgroup keeps tests sharing a cached design, marked xdist_group, on one
# worker); one BLAS thread per worker keeps the cores from being oversubscribed
TEST_WORKERS ?= auto
PYTEST := OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 $(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist loadgroup

test: $(STAMP)  ## the test suite on every core; long checks (marked slow) run on a reduced budget, FDI_SLOW_BUDGET (0.5)
	$(PYTEST)

test-all: $(STAMP)  ## the test suite with the long checks at full budget and 1500 fuzz cases
	FDI_SLOW_BUDGET=1 FDI_FUZZ_CASES=1500 $(PYTEST)

reports: $(STAMP)  ## batch over all bundled benchmarks
	$(BIN)/fdi batch specs/benchmarks --jobs 2 --out reports --junit reports/junit.xml

bench: $(STAMP)  ## performance benchmarks (print ratios against baselines measured in the same run)
	@for f in bench/*.py; do echo "== $$f"; $(BIN)/python $$f || exit 1; done

docs: $(STAMP)  ## the documentation, warnings as errors: docs/_build/html/index.html
	$(BIN)/sphinx-build -q -W -b html docs docs/_build/html
	@echo "documentation written to docs/_build/html/index.html"

lint: $(STAMP)
	$(BIN)/ruff check fdi_cli tests bench

clean:
	rm -rf $(VENV) reports/*/ build docs/_build *.egg-info
