# SMGDiff-RT. `make test` is the one command CI runs; it installs what it needs.
SHELL := /bin/bash
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
DATA ?= data/builtin

.PHONY: setup test data check-data train clean clean-data

setup: $(STAMP)

# Re-installs only when the package metadata changes; the editable install picks up code edits.
$(STAMP): python_server/pyproject.toml
	@test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e 'python_server[test]'
	@touch $(STAMP)

test: setup
	$(PY) -m pyflakes python_server/src tests
	$(PY) -m pytest -q tests

# The built-in dataset (about 100k frames); made once, kept until `make clean-data`.
data: $(DATA)/manifest.json

$(DATA)/manifest.json: | setup
	$(VENV)/bin/smgdiff data synth --out $(DATA)

check-data: data
	$(VENV)/bin/smgdiff data check $(DATA)

# Reproduces models/demo on the built-in dataset: each stage on one thread, side by side (two
# processes on two cores; more torch threads than free cores slows training many times over).
TRAIN_OUT ?= out/train
TRAJECTORY_STEPS ?= 1500
MOTION_STEPS ?= 2500
train: data
	OMP_NUM_THREADS=1 $(VENV)/bin/smgdiff train trajectory --data $(DATA) --out $(TRAIN_OUT) --force \
		--steps $(TRAJECTORY_STEPS) --batch-size 128 --save-every 250 --val-every 250 & trajectory=$$!; \
	OMP_NUM_THREADS=1 $(VENV)/bin/smgdiff train motion --data $(DATA) --out $(TRAIN_OUT) --force \
		--steps $(MOTION_STEPS) --batch-size 128 --save-every 250 --val-every 250 & motion=$$!; \
	wait $$trajectory && wait $$motion
	$(VENV)/bin/smgdiff models ship $(TRAIN_OUT) models/demo

clean:
	rm -rf $(VENV) out reports

clean-data:
	rm -rf $(DATA)
