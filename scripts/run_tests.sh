#!/usr/bin/env bash
# Sets up, builds and runs the whole test suite:
#   1. the Release build (with CUDA code compiled when nvcc is present; GPU tests skip without a GPU),
#   2. the unit tests again under AddressSanitizer + UndefinedBehaviorSanitizer (host code).
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
jobs=$(nproc 2>/dev/null || echo 2)

echo "== [1/2] Release build and full test suite"
"$here/scripts/setup.sh" "$here/build"
(cd "$here/build" && ctest --output-on-failure -j"$jobs")

echo "== [2/2] AddressSanitizer + UndefinedBehaviorSanitizer build, unit tests"
# -O1 -g1 (line tables only): sanitizer reports keep file:line, and the build stays fast on 2 cores.
"$here/scripts/setup.sh" "$here/build-asan" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1" \
  -DCCMKIT_SANITIZE=ON \
  -DCCMKIT_ENABLE_CUDA=OFF -DCCMKIT_BUILD_BENCHMARKS=OFF -DCCMKIT_BUILD_NOTEBOOKS=OFF
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
(cd "$here/build-asan" && ctest --output-on-failure -j"$jobs" -L unit)
echo "== all tests passed"
