# SMGDiff-RT. `make test` is the one command CI runs; it installs what it needs.
SHELL := /bin/bash
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
DATA ?= data/builtin

.PHONY: setup test data check-data clean

setup: $(STAMP)

# Re-installs only when the package metadata changes; the editable install picks up code edits.
$(STAMP): python_server/pyproject.toml
	@test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e 'python_server[test]'
	@touch $(STAMP)

test: setup
	$(PY) -m pytest -q tests

data: setup
	$(VENV)/bin/smgdiff data synth --out $(DATA)

check-data: setup
	$(VENV)/bin/smgdiff data check $(DATA)

clean:
	rm -rf $(VENV) out reports
