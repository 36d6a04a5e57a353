#!/usr/bin/env bash
# Builds the GPU-only configuration (Eigen + CUDA + Catch2, no Ipopt/NLopt/Ceres) with carried
# header copies in .deps/include and runs every test; used on the GPU machine, where no package
# can be installed. Populate .deps once on a development machine:
#   mkdir -p .deps/include && cp -r /usr/include/eigen3 /usr/include/catch2 /usr/include/nlohmann /usr/include/CLI .deps/include/
# (CLI, the header-only CLI11, is optional: with it the racing program ccmkit_racing is built too.)
# Extra arguments are passed to ctest (e.g. -L gpu).
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
deps="$here/.deps/include"
build=${CCMKIT_GPU_BUILD:-/tmp/ccmkit-gpu-build}
nvcc_bin=$(command -v nvcc || echo /usr/local/cuda/bin/nvcc)
cmake -S "$here" -B "$build" -DCMAKE_BUILD_TYPE=Release -DCCMKIT_GPU_ONLY=ON -DCCMKIT_ENABLE_CUDA=ON \
  -DCMAKE_CUDA_COMPILER="$nvcc_bin" -DCCMKIT_WERROR=ON -DCCMKIT_BUILD_BENCHMARKS=OFF \
  -DCCMKIT_EIGEN_INCLUDE_DIR="$deps/eigen3" -DCCMKIT_CATCH2_INCLUDE_DIR="$deps" -DCCMKIT_JSON_INCLUDE_DIR="$deps" \
  $([[ -f $deps/CLI/CLI.hpp ]] && echo "-DCCMKIT_CLI11_INCLUDE_DIR=$deps")
cmake --build "$build" -j"$(nproc)"
cd "$build" && ctest --output-on-failure "$@"
