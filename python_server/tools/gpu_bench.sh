#!/usr/bin/env bash
# The GPU figures of issue 23 in one device call, about 8 minutes on one H100: the served
# generation (`smgdiff bench model --device cuda --served-only`: every skill at batch 1 and 32
# players, eager and padded with CUDA graphs on and off, their calls interleaved) and the server
# under 256 clients (`smgdiff bench server --device cuda --clients 256`, briefly).
#
# Here, once:    python_server/tools/device_wheels.sh           (pyzmq and websockets for the GPU's Python)
# Device call:   command "bash python_server/tools/gpu_bench.sh", carry [".whl"], timeout_s 600
# Back here:     the figures into python_server/docs/performance.md, "The GPU path", with the card
#
# It installs nothing: the source tree runs on the machine's own python3 (PyTorch with CUDA), the
# wheels unpacked to /tmp. $OUT (default out/gpu-bench) gets gpu.txt (the card, driver, torch),
# bench-model.txt and bench-server.txt. SMGDIFF_REHEARSAL=1 runs the same commands on the CPU,
# shortened (MODEL: a model folder, default models/demo): a rehearsal of the script.
set -uo pipefail
ROOT="$(cd "$(dirname "$0")/../.." && pwd)"
cd "$ROOT"
OUT="${OUT:-$ROOT/out/gpu-bench}"
MODEL="${MODEL:-models/demo}"
mkdir -p "$OUT"

source python_server/tools/device_env.sh
describe_machine "$OUT/gpu.txt"

# A rehearsal's limit is wider: the 2-core development machine is slower and busy.
if [[ "${SMGDIFF_REHEARSAL:-}" == 1 ]]; then
  DEVICE=cpu REPEATS=1 WARMUP=0 CLIENTS=4 SECONDS_PER_ROW=3 MODEL_LIMIT=900
elif has_cuda; then
  DEVICE=cuda REPEATS=40 WARMUP=5 CLIENTS=256 SECONDS_PER_ROW=15 MODEL_LIMIT=330
else
  echo "gpu_bench.sh: torch sees no CUDA device here (gpu.txt above); SMGDIFF_REHEARSAL=1 rehearses on a CPU" >&2
  exit 2
fi

status=0
# Compile is left out: Inductor's GPU kernels for six batch sizes take minutes to build.
timeout "$MODEL_LIMIT" "$PYTHON" -m smgdiff bench model --model "$MODEL" --device "$DEVICE" --served-only \
  --path eager padded --cuda-graphs both --repeats "$REPEATS" --warmup "$WARMUP" > "$OUT/bench-model.txt" 2>&1 || status=1
# 256 players at 30 Hz on one GPU, on the GPU's default path (padded, with CUDA graphs).
timeout 150 "$PYTHON" -m smgdiff bench server --model "$MODEL" --device "$DEVICE" --clients "$CLIENTS" \
  --seconds "$SECONDS_PER_ROW" > "$OUT/bench-server.txt" 2>&1 || status=1
cat "$OUT/bench-model.txt" "$OUT/bench-server.txt"
exit $status
