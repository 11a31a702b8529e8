# fdi — every target bootstraps its own virtual environment on a fresh machine.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp
SPEC   ?= three_tank

.PHONY: demo test reports bench lint docs setup clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	touch $(STAMP)

demo: $(STAMP)  ## design the bundled three-tank benchmark and write its report
	$(BIN)/fdi design $(SPEC) --out reports/$(SPEC)
	@echo "report written to reports/$(SPEC)/report.html (and report.md, result.json)"

test: $(STAMP)  ## the test suite (long checks run with FDI_SLOW_BUDGET, default 1.0)
	$(BIN)/python -m pytest -q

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
