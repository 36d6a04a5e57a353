#!/usr/bin/env bash
# Everything of scripts/gpu_run.sh in one device call of bounded length, for binaries built on the
# development machine (GPU_ONLY, static CUDA runtime; see docs/benchmarks.md "GPU runs"):
#   1. the benchmarks alone on the GPU (timings undisturbed), then
#   2. concurrently: the GPU test binaries, the GPU race and the two comparison programs, and the
#      compute-sanitizer memcheck / racecheck runs.
# Each part runs under its own time limit, so the whole call ends in about BENCH_S + REST_S seconds
# whatever hangs. The four summaries, the parity lines and the benchmark table are printed last;
# all logs and outputs are packed into $OUT/gpu_results.tar.xz (the device tool returns at most 8
# files).
#   scripts/gpu_batch.sh PREBUILT_DIR [BENCH_S (default 110)] [REST_S (default 300)]
set -uo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
prebuilt=${1:?usage: gpu_batch.sh PREBUILT_DIR [BENCH_S] [REST_S]}
bench_s=${2:-110}
rest_s=${3:-300}
out=${OUT:-/tmp/ccmkit-gpu-out}
work=/tmp/ccmkit-gpu-batch
rm -rf "$work" && mkdir -p "$work" "$out"
run=("$here/scripts/gpu_run.sh" --prebuilt "$prebuilt")
nvidia-smi -L
# the commit the prebuilt binaries came from (scripts/gpu_pack.sh writes it)
[[ -f $here/gpu-pack/rev.txt ]] && echo "binaries built from $(cat "$here/gpu-pack/rev.txt")"
# timeout signals the whole process group, so a hung test binary ends with its script.
OUT=$work/bench timeout "$bench_s" "${run[@]}" --no-tests --no-sanitizer --bench-iterations 150 > "$work/bench.log" 2>&1
echo "benchmarks: rc=$?"
part() {  # name, extra environment and arguments
  local name=$1; shift
  env OUT="$work/$name" timeout "$rest_s" "$@" > "$work/$name.log" 2>&1
  echo "$name: rc=$?"
}
part tests env CCMKIT_TEST_TIMEOUT=$((rest_s / 2)) "${run[@]}" --no-sanitizer --no-bench &
part programs env CCMKIT_NOTEBOOK_TIMEOUT=$((rest_s * 2 / 5)) "${run[@]}" --no-tests --no-bench --no-sanitizer --race --notebooks &
part sanitizer env CCMKIT_SANITIZE_TIMEOUT=$((rest_s / 7)) "${run[@]}" --no-tests --no-bench &
wait
tar cJf "$out/gpu_results.tar.xz" -C "$(dirname "$work")" "$(basename "$work")"
cp "$work/bench/bench_rmppi_gpu.md" "$out/" 2>/dev/null
for p in bench tests sanitizer programs; do
  echo "=== $p"
  cat "$work/$p/summary.txt" 2>/dev/null || tail -5 "$work/$p.log"
done
echo "=== parity (worst relative errors, GPU vs CPU)"
sort -u "$work/tests/parity.txt" 2>/dev/null | head -60
echo "=== benchmarks"
head -70 "$work/bench/bench_rmppi_gpu.md" 2>/dev/null || tail -20 "$work/bench.log"
