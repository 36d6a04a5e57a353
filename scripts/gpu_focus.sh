#!/usr/bin/env bash
# A short, bounded GPU session on the device machine (one call of the device tool): builds the
# GPU-only configuration of just the given test and benchmark targets (headers carried in
# .deps/include), runs those tests, the differential-drive kernels under Nsight Compute
# (gpu_run.sh --profile's recipe) and bench_rmppi_gpu; logs go to $OUT.
#   scripts/gpu_focus.sh [target ...]   (default: the controller parity test, the diff-drive test and the benchmark)
set -uo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
out=${OUT:-/tmp/ccmkit-gpu-out}
mkdir -p "$out"
build=${CCMKIT_GPU_BUILD:-/tmp/ccmkit-gpu-build}
deps="$here/.deps/include"
targets=("$@")
((${#targets[@]})) || targets=(test_rmppi_cuda test_diff_drive_gpu bench_rmppi_gpu)
nvidia-smi --query-gpu=name,driver_version,clocks.sm,clocks.max.sm --format=csv > "$out/device.txt" 2>&1
t0=$(date +%s)
cmake -S "$here" -B "$build" -DCMAKE_BUILD_TYPE=Release -DCCMKIT_GPU_ONLY=ON -DCCMKIT_ENABLE_CUDA=ON \
  -DCMAKE_CUDA_COMPILER="$(command -v nvcc || echo /usr/local/cuda/bin/nvcc)" -DCCMKIT_WERROR=ON \
  -DCCMKIT_BUILD_BENCHMARKS=OFF -DCCMKIT_EIGEN_INCLUDE_DIR="$deps/eigen3" -DCCMKIT_CATCH2_INCLUDE_DIR="$deps" \
  -DCCMKIT_JSON_INCLUDE_DIR="$deps" -DCCMKIT_CLI11_INCLUDE_DIR="$deps" > "$out/configure.log" 2>&1 &&
  cmake --build "$build" -j"$(nproc)" --target "${targets[@]}" > "$out/build.log" 2>&1
rc=$?
echo "build rc=$rc in $(( $(date +%s) - t0 )) s" | tee "$out/summary.txt"
((rc == 0)) || { tail -30 "$out/build.log"; exit 1; }
for t in "${targets[@]}"; do
  bin=$(find "$build" -type f -name "$t" -perm -u+x | head -1)
  [[ $t == test_* && -n $bin ]] || continue
  timeout 200 "$bin" > "$out/$t.log" 2>&1
  echo "$t rc=$? $(grep -E 'test cases|All tests passed' "$out/$t.log" | tail -1)" | tee -a "$out/summary.txt"
  grep -E "worst relative|rel err" "$out/$t.log" >> "$out/parity.txt"
done
bench="$build/rmppi/bench_gpu/bench_rmppi_gpu"
if [[ -x $bench ]]; then
  ncu_bin=$(command -v ncu || ls /usr/local/cuda/bin/ncu /opt/nvidia/nsight-compute/*/ncu 2>/dev/null | head -1)
  for n in 128 2048 16384; do
    timeout 90 "$bench" --iterations 100 --only diff_drive_nograph --samples "$n" >> "$out/wall_nograph.txt" 2>&1
    timeout 90 "$bench" --iterations 100 --only diff_drive --samples "$n" >> "$out/wall_graph.txt" 2>&1
    [[ -x $ncu_bin ]] && timeout 120 "$ncu_bin" --clock-control none --cache-control none --print-summary per-kernel \
      --metrics gpu__time_duration.sum,launch__grid_size,launch__block_size,launch__registers_per_thread \
      "$bench" --iterations 10 --only diff_drive_nograph --samples "$n" > "$out/profile_$n.txt" 2>&1
    echo "profile $n rc=$?" >> "$out/summary.txt"
  done
  [[ ${CCMKIT_FULL_BENCH:-0} == 1 ]] && timeout 200 "$bench" --iterations 100 --markdown "$out/bench_rmppi_gpu.md" > "$out/bench.log" 2>&1
fi
cat "$out/summary.txt"; cat "$out/wall_graph.txt" "$out/wall_nograph.txt" 2>/dev/null | grep "|"
