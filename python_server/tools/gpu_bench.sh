#!/usr/bin/env bash
# The GPU figures of issue 23 in one run, about 8 minutes on one H100: the served generation
# (`smgdiff bench model --device cuda --served-only`: every skill at batch 1 and 32 players, eager
# and padded with CUDA graphs on and off, side by side) and the server under 256 clients
# (`smgdiff bench server --device cuda --clients 256`, briefly). Everything it prints, and the
# card's name, lands in $OUT (default out/gpu): gpu.txt, bench-model.txt, bench-server.txt.
#
# Run from the repository root on the GPU machine: `bash python_server/tools/gpu_bench.sh`
# (or `make bench-gpu`). It installs nothing: it runs the source tree with the machine's own
# python3 (PyTorch with CUDA). Of the package's dependencies the lent machines lack pyzmq and
# websockets; they travel as wheels in .whl/, fetched on the development machine first:
#   echo /.whl/ >> .git/info/exclude
#   python3 -m pip download --no-deps --only-binary=:all: --python-version 3.12 --implementation cp \
#     --platform manylinux_2_28_x86_64 --platform manylinux_2_17_x86_64 -d .whl pyzmq==27.3.0 websockets==17.4
# and are unpacked to /tmp from there (the device tool's README: carry .whl).
set -uo pipefail
OUT=${OUT:-out/gpu}
PY=${PYTHON:-python3}
mkdir -p "$OUT"
if compgen -G ".whl/*.whl" >/dev/null; then
  "$PY" -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target /tmp/smgdiff-site .whl/*.whl \
    || { echo "gpu_bench: the wheels in .whl/ did not install" >&2; exit 1; }
  export PYTHONPATH=/tmp/smgdiff-site
fi
export PYTHONPATH="$PWD/python_server/src${PYTHONPATH:+:$PYTHONPATH}" PYTHONUNBUFFERED=1
{
  date -u
  git rev-parse --short HEAD 2>/dev/null || true
  nvidia-smi --query-gpu=name,memory.total,driver_version,clocks.max.sm --format=csv || true
  "$PY" -c "import torch; print('torch', torch.__version__, 'CUDA', torch.version.cuda, torch.cuda.get_device_name())"
  nproc; uptime
} 2>&1 | tee "$OUT/gpu.txt"
"$PY" -c "import torch; assert torch.cuda.is_available(), 'torch finds no CUDA GPU'" || exit 1

status=0
# The served rows: 6 skills at batch 1 and 32 players, each timed on eager, padded+graphs and
# padded in turn (compile is left out: Inductor's GPU kernels take minutes to build).
timeout 330 "$PY" -m smgdiff bench model --model models/demo --device cuda --served-only --path eager padded \
  --cuda-graphs both --repeats 40 --warmup 5 2>&1 | tee "$OUT/bench-model.txt" || status=1
# 256 players at 30 Hz on one GPU, the padded path with CUDA graphs (the GPU default).
timeout 150 "$PY" -m smgdiff bench server --model models/demo --device cuda --execution padded --clients 256 \
  --seconds 15 2>&1 | tee "$OUT/bench-server.txt" || status=1
exit $status
