#!/usr/bin/env bash
# Sets up, builds and runs ccmkit's main job with its embedded defaults; results go to ./out/.
# Builds only what the main job needs (its own build folder build-main/: no tests, no benchmarks,
# no offline synthesis; the CUDA back end only when a GPU is present, since without one the
# programs run on the CPU anyway). The test command (scripts/run_tests.sh) builds everything.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
start=$(date +%s)
stage() { echo "[main $1/3 +$(( $(date +%s) - start ))s] $2"; }
cuda=OFF
if [ -x /usr/local/cuda/bin/nvcc ] && command -v nvidia-smi >/dev/null && nvidia-smi -L >/dev/null 2>&1; then
  cuda=ON
fi
stage 1 "packages, configure and build of ccmkit_main_job (CUDA back end: $cuda)"
CCMKIT_BUILD_TARGETS=ccmkit_main_job "$here/scripts/setup.sh" "$here/build-main" \
  -DCCMKIT_BUILD_TESTS=OFF -DCCMKIT_BUILD_BENCHMARKS=OFF -DCCMKIT_ENABLE_CUDA=$cuda
out=${CCMKIT_OUT:-"$here/out"}
mkdir -p "$out"
stage 2 "running the main job into $out"
"$here/build-main/notebooks_cpp/ccmkit_main_job" --out "$out" "$@"
stage 3 "done: $out/index.md"
