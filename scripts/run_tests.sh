#!/usr/bin/env bash
# Sets up, builds and runs the whole test suite:
#   1. the Release build (with CUDA code compiled when nvcc is present; GPU tests skip without a GPU),
#   2. the unit tests again under AddressSanitizer + UndefinedBehaviorSanitizer (host code; only the
#      unit-test targets are built),
#   3. the libFuzzer harnesses (fuzz/, clang; only the fuzz targets and their libraries are built),
#      each run for a few seconds on its committed seed corpus (skipped when clang is missing).
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
jobs=$(nproc 2>/dev/null || echo 2)

# CUDA code without a GPU to run it (CI): compiled to PTX only (CMAKE_CUDA_ARCHITECTURES=90-virtual;
# the driver JIT-compiles it if it is ever run), which checks the same code with -Werror and skips
# ptxas (about 40% of nvcc's time here). With a GPU visible, or CCMKIT_CUDA_ARCHITECTURES set, the
# real architectures are built.
cuda_arch=()
if [ -n "${CCMKIT_CUDA_ARCHITECTURES:-}" ]; then
  cuda_arch=(-DCMAKE_CUDA_ARCHITECTURES="$CCMKIT_CUDA_ARCHITECTURES")
elif ! nvidia-smi -L >/dev/null 2>&1; then
  cuda_arch=(-DCMAKE_CUDA_ARCHITECTURES=90-virtual)
  echo "[tests] no GPU visible: CUDA code compiled to PTX only (90-virtual); the GPU tests will skip"
fi

echo "== [1/3] Release build and full test suite"
"$here/scripts/setup.sh" "$here/build" "${cuda_arch[@]}"
(cd "$here/build" && ctest --output-on-failure -j"$jobs")

echo "== [2/3] AddressSanitizer + UndefinedBehaviorSanitizer build (GCC), unit tests"
# -O1 -g1 (line tables only): sanitizer reports keep file:line, and the build stays fast on 2 cores.
# Only the unit-test targets are built (no programs, benchmarks, examples or Python module).
# (Why not one clang build for this stage and the next: libFuzzer's instrumentation, trace-cmp in
# particular, makes the unit tests 4-5x slower, 365 s against 84 s, which costs what sharing the
# library compile saves; docs/benchmarks.md "Build time of the test command".)
"$here/scripts/setup.sh" "$here/build-asan" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1" \
  -DCCMKIT_SANITIZE=ON -DCCMKIT_ENABLE_CUDA=OFF -DCCMKIT_BUILD_BENCHMARKS=OFF -DCCMKIT_BUILD_NOTEBOOKS=OFF \
  -DCCMKIT_BUILD_PYTHON=OFF --configure-only
mapfile -t asan_targets < <(cd "$here/build-asan" && ctest -N -L unit 2>/dev/null | sed -n 's/^ *Test *#[0-9]*: //p')
cmake --build "$here/build-asan" -j"$jobs" --target "${asan_targets[@]}"
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
(cd "$here/build-asan" && ctest --output-on-failure -j"$jobs" -L unit)

echo "== [3/3] libFuzzer harnesses (clang), a few seconds each on their seed corpus"
fuzz_probe=$(mktemp -d)
if command -v clang++ >/dev/null && echo 'extern "C" int LLVMFuzzerTestOneInput(const unsigned char*, unsigned long) { return 0; }' |
   clang++ -x c++ -fsanitize=fuzzer,address,undefined - -o "$fuzz_probe/probe" 2>/dev/null; then
  cmake -S "$here" -B "$here/build-fuzz" -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1" -DCCMKIT_WERROR=ON -DCCMKIT_BUILD_FUZZERS=ON -DCCMKIT_BUILD_TESTS=OFF \
    -DCCMKIT_ENABLE_CUDA=OFF -DCCMKIT_BUILD_BENCHMARKS=OFF
  # CCMKIT_FUZZ_TARGETS selects a subset (e.g. to leave out fuzz_cli, which needs the Ipopt module).
  read -r -a fuzz_targets <<< "${CCMKIT_FUZZ_TARGETS:-fuzz_metric_file fuzz_network_file fuzz_cli fuzz_settings fuzz_geodesic}"
  cmake --build "$here/build-fuzz" -j"$jobs" --target "${fuzz_targets[@]}"
  fuzz_regex=$(IFS='|'; echo "^(${fuzz_targets[*]})\$")
  (cd "$here/build-fuzz" && ctest --output-on-failure -L fuzz -R "$fuzz_regex")
else
  echo "[fuzz] clang++ with the libFuzzer runtime not found: fuzz targets skipped (install clang and libclang-rt-14-dev)"
fi
rm -rf "$fuzz_probe"
echo "== all tests passed"
