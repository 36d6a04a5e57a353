#!/usr/bin/env bash
# One call on the GPU machine: builds the GPU-only configuration (Eigen, CUDA and Catch2 from the
# carried .deps/include; no Ipopt, NLopt or Ceres), runs every test (GPU tests included), runs the
# CUDA test binaries under compute-sanitizer memcheck and racecheck, runs the GPU benchmarks and
# prints a summary table last. Logs and the benchmark table go to $OUT (or /tmp/ccmkit-gpu-out).
#   scripts/gpu_run.sh [--prebuilt BUILD_DIR] [--no-tests] [--no-sanitizer] [--no-bench] [--bench-iterations N]
#                      [--race] [--notebooks] [--profile]
# --race: also a short GPU race of ccmkit_racing (1 lap at 7 m/s per controller, analytic model;
# built when .deps/include holds CLI/CLI.hpp), output in $OUT/racing.
# --notebooks: also ccmkit_free_energy_bound and ccmkit_controller_comparison on the GPU at their GPU
# default sizes (built when .deps/include holds CLI/CLI.hpp; CCMKIT_NOTEBOOK_TIMEOUT seconds each,
# default 420), output in $OUT/free_energy_bound and $OUT/controller_comparison.
# --profile: the kernels of one differential-drive MPPI step under Nsight Compute (ncu, clocks left
# alone), without the CUDA graph so every launch is seen, at 128, 2048 and 16384 samples: per-kernel
# GPU durations in $OUT/profile_<n>.txt, to set against the step's host wall time.
set -uo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
out=${OUT:-/tmp/ccmkit-gpu-out}
mkdir -p "$out"
sanitizer=1 bench=1 tests=1 iters=300 prebuilt="" race=0 notebooks=0 profile=0
while (($#)); do
  case $1 in
    --prebuilt) prebuilt=$2; shift ;;  # run binaries built elsewhere (GPU_ONLY, static CUDA runtime)
    --no-sanitizer) sanitizer=0 ;;
    --no-bench) bench=0 ;;
    --no-tests) tests=0 ;;  # skip the GPU test binaries (e.g. a second, concurrent call for the programs)
    --bench-iterations) iters=$2; shift ;;
    --race) race=1 ;;
    --notebooks) notebooks=1 ;;
    --profile) profile=1 ;;
    *) echo "unknown argument $1" >&2; exit 2 ;;
  esac
  shift
done
build=${CCMKIT_GPU_BUILD:-/tmp/ccmkit-gpu-build}
deps="$here/.deps/include"
nvcc_bin=$(command -v nvcc || echo /usr/local/cuda/bin/nvcc)
san=$(command -v compute-sanitizer || echo /usr/local/cuda/bin/compute-sanitizer)
declare -a summary
row() { summary+=("$(printf '%-44s %s' "$1" "$2")"); printf '%-44s %s\n' "$1" "$2" >> "$out/summary.txt"; }

nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader > "$out/device.txt" 2>&1
start=$(date +%s)
if [ -n "$prebuilt" ]; then
  # Binaries built on a development machine: their compiled-in source directory must resolve here.
  build=$(cd "$here" && cd "$prebuilt" && pwd)
  src=$(grep -m1 -o 'CMAKE_HOME_DIRECTORY:INTERNAL=.*' "$build/CMakeCache.txt" | cut -d= -f2)
  if [ -n "$src" ] && [ ! -e "$src/offline/metrics" ]; then mkdir -p "$(dirname "$src")" && ln -sfn "$here" "$src"; fi
  row "build" "prebuilt ($prebuilt, source dir $src)"
elif cmake -S "$here" -B "$build" -DCMAKE_BUILD_TYPE=Release -DCCMKIT_GPU_ONLY=ON -DCCMKIT_ENABLE_CUDA=ON \
    -DCMAKE_CUDA_COMPILER="$nvcc_bin" -DCCMKIT_WERROR=ON -DCCMKIT_BUILD_BENCHMARKS=OFF \
    -DCCMKIT_EIGEN_INCLUDE_DIR="$deps/eigen3" -DCCMKIT_CATCH2_INCLUDE_DIR="$deps" -DCCMKIT_JSON_INCLUDE_DIR="$deps" \
    $([[ -f $deps/CLI/CLI.hpp ]] && echo "-DCCMKIT_CLI11_INCLUDE_DIR=$deps") \
    > "$out/configure.log" 2>&1 && cmake --build "$build" -j"$(nproc)" > "$out/build.log" 2>&1; then
  row "build (GPU_ONLY, -Werror)" "ok in $(( $(date +%s) - start )) s"
else
  row "build (GPU_ONLY, -Werror)" "FAILED (build.log)"
  tail -40 "$out/build.log"
  printf '%s\n' "${summary[@]}"
  exit 1
fi

gpu_tests=$(find "$build/tests" -maxdepth 2 -type f \( -name "test_*_gpu" -o -name "test_*_cuda" \) | sort)
if [ -z "$prebuilt" ]; then
  (cd "$build" && ctest --output-on-failure -j4 > "$out/ctest.log" 2>&1)
  rc=$?
  row "ctest (all, GPU included)" "$(grep -E 'tests passed|tests failed' "$out/ctest.log" | tail -1) rc=$rc"
  grep -E "^[0-9]+/[0-9]+ Test" "$out/ctest.log" | grep -v " Passed" | head -20
fi
if ((tests)); then
  for t in $gpu_tests; do
    name=$(basename "$t")
    timeout ${CCMKIT_TEST_TIMEOUT:-300} "$t" > "$out/$name.log" 2>&1
    trc=$?
    row "$name" "rc=$trc $(grep -E 'test cases|All tests passed' "$out/$name.log" | tail -1)"
    grep -A3 -E "worst relative|rel err" "$out/$name.log" | grep -E "worst relative|rel err" | sed 's/^ *//' >> "$out/parity.txt"
    ((trc != 0)) && grep -B2 -A12 -E "FAILED|failed" "$out/$name.log" | head -60
  done
fi

if ((bench)); then
  "$build/rmppi/bench_gpu/bench_rmppi_gpu" --iterations "$iters" --markdown "$out/bench_rmppi_gpu.md" > "$out/bench.log" 2>&1
  row "bench_rmppi_gpu" "rc=$? (bench_rmppi_gpu.md)"
fi

if ((profile)); then
  ncu_bin=$(command -v ncu || ls /usr/local/cuda/bin/ncu /opt/nvidia/nsight-compute/*/ncu 2>/dev/null | head -1)
  if [[ -x $ncu_bin ]]; then
    for n in 128 2048 16384; do
      # 30 timed steps after warm-up; the summary averages each kernel over its launches.
      timeout 150 "$ncu_bin" --clock-control none --cache-control none --print-summary per-kernel \
        --metrics gpu__time_duration.sum,launch__grid_size,launch__block_size,launch__registers_per_thread \
        "$build/rmppi/bench_gpu/bench_rmppi_gpu" --iterations 30 --only diff_drive_nograph --samples "$n" \
        > "$out/profile_$n.txt" 2>&1
      row "ncu diff-drive step, $n samples" "rc=$? (profile_$n.txt)"
    done
  else
    row "ncu profile" "ncu not found"
  fi
fi

if ((race)); then
  if [[ -x "$build/notebooks_cpp/racing/ccmkit_racing" ]]; then
    timeout 300 "$build/notebooks_cpp/racing/ccmkit_racing" --backend gpu --model analytic --seeds 1 --laps 1 --speeds 7 \
      --plots false --out "$out/racing" > "$out/racing.log" 2>&1
    row "ccmkit_racing --backend gpu (1 lap)" "rc=$? (racing.log, racing/racing_report.md)"
  else
    row "ccmkit_racing --backend gpu (1 lap)" "not built (GPU_ONLY needs CLI11: .deps/include/CLI/CLI.hpp)"
  fi
fi

if ((notebooks)); then
  for prog in free_energy_bound controller_comparison; do
    bin="$build/notebooks_cpp/ccmkit_$prog"
    if [[ -x "$bin" ]]; then
      t0=$(date +%s)
      timeout ${CCMKIT_NOTEBOOK_TIMEOUT:-420} "$bin" --backend gpu --out "$out/$prog" > "$out/$prog.log" 2>&1
      prc=$?
      row "ccmkit_$prog --backend gpu" "rc=$prc in $(( $(date +%s) - t0 )) s ($prog.log, $prog/report.md)"
      ((prc != 0)) && tail -20 "$out/$prog.log"
    else
      row "ccmkit_$prog --backend gpu" "not built (GPU_ONLY needs CLI11: .deps/include/CLI/CLI.hpp)"
    fi
  done
fi

if ((sanitizer)); then
  # The controllers' kernels (test_rmppi_cuda) and the shared rollout code (test_rmppi_gpu, test_diff_drive_gpu)
  # by default; CCMKIT_SANITIZE_TESTS="all" or a list of names for others.
  sel=${CCMKIT_SANITIZE_TESTS:-"test_rmppi_cuda test_rmppi_gpu test_diff_drive_gpu"}
  for t in $gpu_tests; do
    name=$(basename "$t")
    [ "$sel" = all ] || [[ " $sel " == *" $name "* ]] || continue
    for tool in memcheck racecheck; do
      CCMKIT_GPU_TEST_SAMPLES=64 timeout ${CCMKIT_SANITIZE_TIMEOUT:-100} "$san" --tool "$tool" --error-exitcode 9 "$t" > "$out/sanitizer-$tool-$name.log" 2>&1
      src=$?
      errs=$(grep -Eo "ERROR SUMMARY: [0-9]+ error|RACECHECK SUMMARY: [0-9]+ hazard" "$out/sanitizer-$tool-$name.log" | tail -1)
      row "$tool $name" "rc=$src ${errs:-no summary}"
    done
  done
fi


echo
echo "== parity (worst relative errors, GPU vs CPU) =="
cat "$out/parity.txt" 2>/dev/null
if ((bench)); then echo; echo "== benchmarks =="; cat "$out/bench_rmppi_gpu.md" 2>/dev/null || tail -20 "$out/bench.log"; fi
echo
echo "== summary ($(cat "$out/device.txt")) =="
printf '%s\n' "${summary[@]}"
