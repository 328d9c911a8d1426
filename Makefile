# make demo: certify, simulate and report the bundled paper example.  make test: lint (ruff), types (mypy),
# the API reference (make docs), then the whole test suite.
# Both create/refresh the local virtual environment .venv first.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test docs venv clean bench sync-docs

venv: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

DEMO_SPEC := examples/single_link_manipulator.toml
DEMO := build/demo
demo: $(STAMP)
	mkdir -p $(DEMO)
	$(BIN)/spikecert certify $(DEMO_SPEC) --json $(DEMO)/certificate.json
	$(BIN)/spikecert simulate $(DEMO_SPEC) --json $(DEMO)/simulation.json
	$(BIN)/spikecert report $(DEMO_SPEC) -o $(DEMO)/report.html --from-json $(DEMO)/certificate.json $(DEMO)/simulation.json
	@echo "report: $(CURDIR)/$(DEMO)/report.html"

test: $(STAMP)
	$(BIN)/ruff check spikecert tests benchmarks docs/api
	$(BIN)/mypy
	$(MAKE) docs
	$(BIN)/python -m pytest -q

# The API reference (docs/api, Sphinx + numpydoc) in build/docs/index.html.  Every warning is an
# error, unresolved cross-references included (-n); -E rebuilds from scratch, because Sphinx does
# not re-report the warnings of pages it does not re-read.
DOCS := build/docs
docs: $(STAMP)
	$(BIN)/sphinx-build -E -W --keep-going -n -q -b html docs/api $(DOCS)
	@echo "API reference: $(CURDIR)/$(DOCS)/index.html"

# After adding a check to spikecert/certify/registry.py: the README's table of checks and
# the certificate schema's list of check ids are generated from the registry.
sync-docs: $(STAMP)
	$(BIN)/python -c "import pathlib, spikecert.certify.registry as r; print(r.sync_docs(pathlib.Path('.'), write=True) or 'up to date')"

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_simulate.py

clean:
	rm -rf $(VENV) build *.egg-info
