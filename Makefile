# make demo: certify, simulate and report the bundled paper example.  make test: lint (ruff) and the
# fast tier of the test suite (every check, route, link configuration, command, exit code and output
# format once; minutes).  make test-all, what CI runs (.ci/run): lint, types (mypy), the API reference
# (make docs), then the whole suite (SPIKECERT_TEST_ALL=1: campaigns, end-to-end, notebook, browser,
# slow tests; CONTRIBUTING.md, "Test tiers").  Both test targets run pytest on PYTEST_WORKERS processes.
# All of them create/refresh the local virtual environment .venv first, each with what it needs: the demo
# spikecert alone (pip install -e .), the tests also the test, docs, data, notebook and sweep extras
# (-e '.[test]'); make venv is the latter, the development environment.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
DEMO_STAMP := $(VENV)/.installed-demo
TEST_STAMP := $(VENV)/.installed-test

.PHONY: demo test test-all docs venv clean bench sync-docs

venv: $(TEST_STAMP)

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(DEMO_STAMP): pyproject.toml setup.py | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	touch $(DEMO_STAMP)

# The test environment holds the demo's too.
$(TEST_STAMP): pyproject.toml setup.py | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(TEST_STAMP) $(DEMO_STAMP)

DEMO_SPEC := examples/single_link_manipulator.toml
DEMO := build/demo
demo: $(DEMO_STAMP)
	mkdir -p $(DEMO)
	$(BIN)/spikecert certify $(DEMO_SPEC) --json $(DEMO)/certificate.json
	$(BIN)/spikecert simulate $(DEMO_SPEC) --json $(DEMO)/simulation.json
	$(BIN)/spikecert report $(DEMO_SPEC) -o $(DEMO)/report.html --from-json $(DEMO)/certificate.json $(DEMO)/simulation.json
	@echo "report: $(CURDIR)/$(DEMO)/report.html"

# pytest-xdist: one process per core of the reference machine (2); loadfile sends each test file to
# one worker, so that a module's fixtures (scope="module": a design, a certificate) are made once.
PYTEST_WORKERS ?= 2
# Each worker's BLAS on one thread (OMP_NUM_THREADS=1: OpenBLAS would start one thread per core in
# every worker, 4 busy threads on 2 cores, about twice the CPU for the same tests). Python may write its
# bytecode caches (__pycache__, ignored by git) even where the machine's environment forbids it
# (PYTHONDONTWRITEBYTECODE=1 here): otherwise each worker rewrites and compiles every test module,
# and every command a test starts compiles spikecert again.
PYTEST := OMP_NUM_THREADS=1 PYTHONDONTWRITEBYTECODE= $(BIN)/python -m pytest -q -n $(PYTEST_WORKERS) --dist loadfile
LINT := $(BIN)/ruff check spikecert tests benchmarks tools docs/api

test: $(TEST_STAMP)
	$(LINT)
	$(PYTEST)

test-all: $(TEST_STAMP)
	$(LINT)
	$(BIN)/mypy
	$(MAKE) docs
	SPIKECERT_TEST_ALL=1 $(PYTEST)

# The API reference (docs/api, Sphinx + numpydoc) in build/docs/index.html.  Every warning is an
# error, unresolved cross-references included (-n); -E rebuilds from scratch, because Sphinx does
# not re-report the warnings of pages it does not re-read.
DOCS := build/docs
docs: $(TEST_STAMP)
	$(BIN)/sphinx-build -E -W --keep-going -n -q -b html docs/api $(DOCS)
	@echo "API reference: $(CURDIR)/$(DOCS)/index.html"

# After adding a check to spikecert/certify/registry.py: the table of checks of docs/cli.md and
# the certificate schema's list of check ids are generated from the registry.
sync-docs: $(TEST_STAMP)
	$(BIN)/python -c "import pathlib, spikecert.certify.registry as r; print(r.sync_docs(pathlib.Path('.'), write=True) or 'up to date')"

bench: $(TEST_STAMP)
	$(BIN)/python benchmarks/bench_simulate.py

clean:
	rm -rf $(VENV) build *.egg-info
