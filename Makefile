# SMGDiff-RT. `make test` is the one command CI runs; it installs what it needs.
SHELL := /bin/bash
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
DATA ?= data/builtin

.PHONY: setup mono chromium play test test-csharp demo serve bench bench-gpu data check-data train train-cm eval samples clean clean-data

setup: $(STAMP) mono chromium

# Re-installs only when the package metadata changes; the editable install picks up code edits.
$(STAMP): python_server/pyproject.toml
	@test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e 'python_server[test]'
	@touch $(STAMP)

# mono's C# compiler and NUnit 2.6 build and test the Unity client's engine-free Core
# (unity_client/build.sh); Debian packages, installed once.
SUDO := $(if $(filter 0,$(shell id -u)),,sudo)
mono:
	@command -v mcs >/dev/null && command -v nunit-console >/dev/null || { \
		$(SUDO) apt-get update -qq && \
		$(SUDO) env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq mono-devel nunit-console >/dev/null; }

# Debian's Chromium runs the web client's tests headless (tests/test_web_client.py drives it over
# the DevTools protocol); installed once, about 40 s with its update.
chromium:
	@command -v chromium >/dev/null || { \
		$(SUDO) apt-get update -qq && \
		$(SUDO) env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null; }

# The C# tests and the headless client run inside pytest (tests/test_csharp.py).
test: setup
	$(PY) -m pyflakes python_server/src tests
	$(PY) -m pytest -q tests

# The main command: the server on the shipped model, a shipped recording replayed through it,
# out/demo.gif and out/demo-report.json. The server stops when the replay ends (or fails).
DEMO_RECORDING ?= tests/recordings/trick-shoot-celebrate.jsonl
DEMO_PORT ?= 5555
demo: setup
	@mkdir -p out
	@OMP_NUM_THREADS=1 $(VENV)/bin/smgdiff serve --model models/demo --port $(DEMO_PORT) --tcp-port 0 --ws-port 0 \
		2> out/demo-server.log & server=$$!; trap "kill $$server 2>/dev/null; wait $$server" EXIT; \
	OMP_NUM_THREADS=1 $(VENV)/bin/smgdiff replay $(DEMO_RECORDING) --server zmq://127.0.0.1:$(DEMO_PORT) \
		--wait 120 --gif out/demo.gif --report out/demo-report.json

# Serve the shipped model for the Unity client (ZeroMQ 5555, plain TCP 5556; WebSocket and the
# web page on 5557; Ctrl-C stops it).
serve: setup
	$(VENV)/bin/smgdiff serve --model models/demo

# Play in a browser: the server on the shipped model and its web page at http://127.0.0.1:PLAY_PORT/
# (the address is printed; Ctrl-C stops it). Needs only the Python install, no browser of ours.
PLAY_PORT ?= 5557
play: $(STAMP)
	$(VENV)/bin/smgdiff play --model models/demo --ws-port $(PLAY_PORT)

# Latency figures: one generation (eager and compiled) and the server under 1, 8 and 32 clients.
bench: setup
	$(VENV)/bin/smgdiff bench model --model models/demo --threads 1 --repeats 60 --warmup 10
	$(VENV)/bin/smgdiff bench server --model models/demo --clients 1 8 32 --seconds 10 --threads 1

# The GPU figures (on a machine with a CUDA GPU and PyTorch; installs nothing, about 8 minutes):
# python_server/tools/gpu_bench.sh says what it runs and where the figures go.
bench-gpu:
	bash python_server/tools/gpu_bench.sh

# Only the C# EditMode tests, with NUnit's own output.
test-csharp: setup
	unity_client/build.sh test

# The built-in dataset (python_server/docs/dataset.md); made once, remade when the generator's version
# changes, kept until `make clean-data`. A DATA folder that is not a built-in set (Soccer-X) is
# left alone.
data: setup
	@$(VENV)/bin/smgdiff data synth --out $(DATA) --update

check-data: data
	$(VENV)/bin/smgdiff data check $(DATA)

# Reproduces models/demo on the built-in dataset: the recipe RECIPE (models/demo/recipe.toml, every
# length and setting of it): four runs one after another, each on every core (TGM, TGM fine-tune,
# motion denoiser, motion fine-tune; the fine-tunes draw every skill equally often), then the ship
# with the shipped skill guidance and the card's hand-written notes (models/demo/NOTES.md). Every
# run checkpoints and `--continue`s, so `make train` again after an interruption goes on where it
# stopped (TRAIN_FRESH=1 starts over). Why the recipe has this shape and what it costs:
# python_server/docs/training.md.
TRAIN_OUT ?= out/train
TRAIN_THREADS ?= $(shell nproc 2>/dev/null || echo 2)
TRAIN_FRESH ?=
RECIPE ?= models/demo/recipe.toml
TRAIN = OMP_NUM_THREADS=$(TRAIN_THREADS) $(VENV)/bin/smgdiff train
train: data
	$(TRAIN) recipe $(RECIPE) --data $(DATA) --out $(TRAIN_OUT) $(if $(TRAIN_FRESH),--fresh)

# The CM baseline of the evaluation, trained as its own model (CAMDM's condition: past motion,
# skill, a target direction, speed and heading; CAMDM's recipe scaled to 2 cores, the defaults of
# `smgdiff train cm`): out/train-cm, shipped to models/cm with its card (its time:
# python_server/docs/training.md).
CM_OUT ?= out/train-cm
train-cm: data
	$(TRAIN) cm --data $(DATA) --out $(CM_OUT) $(if $(TRAIN_FRESH),--force,--continue)
	$(VENV)/bin/smgdiff models ship-cm $(CM_OUT) models/cm

# The paper's tables for models/demo against its ablations and baselines, on the built-in test
# players and the recorded input streams, every figure with its 95% interval: reports/eval.md and
# reports/eval.json (python_server/docs/evaluation.md says how long; EVAL_SPLIT=validation
# for the players tuning choices are made on). models/eval (the evaluator behind FID) is shipped;
# `smgdiff train evaluator --data $(DATA) --out models/eval --force` remakes it.
EVAL_OUT ?= reports
EVAL_SPLIT ?= test
eval: data
	OMP_NUM_THREADS=1 $(VENV)/bin/smgdiff eval --model models/demo --data $(DATA) --split $(EVAL_SPLIT) --out $(EVAL_OUT)

# One held-out player's clip of every skill (the skill table's, `smgdiff skills --names`),
# generated along its trajectory beside the ground truth: out/samples/<skill>.gif (about 5 s
# each). RAW=1 shows the model's frames without the motion cleanup.
SAMPLES_OUT ?= out/samples
samples: data
	@mkdir -p $(SAMPLES_OUT)
	skills=$$($(VENV)/bin/smgdiff skills --names) || exit 1; \
	for skill in $$skills; do \
		OMP_NUM_THREADS=1 $(VENV)/bin/smgdiff sample --model models/demo --data $(DATA) --skill $$skill \
			--out $(SAMPLES_OUT)/$$skill$(if $(RAW),-raw).gif $(if $(RAW),--no-cleanup) || exit 1; \
	done

clean:
	rm -rf $(VENV) out reports

clean-data:
	rm -rf $(DATA)
