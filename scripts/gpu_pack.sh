#!/usr/bin/env bash
# Builds the GPU binaries on a machine without a GPU (CCMKIT_GPU_ONLY, static CUDA runtime, so the
# device machine needs no CUDA libraries or package registry) and packs them for one device call:
#   scripts/gpu_pack.sh [BUILD_DIR (default build-gpu)]
# writes gpu-bin/ (the binaries at their build-tree paths plus CMakeCache.txt, stripped) and
# gpu-pack/bin.tar.xz with gpu-pack/rev.txt (the commit they were built from, "-dirty" when the
# working tree had changes). Both folders are ignored by git. Then, on the device:
#   tar xJf gpu-pack/bin.tar.xz && scripts/gpu_batch.sh gpu-bin 110 300   (carry gpu-pack)
# About 17 minutes on 2 cores from scratch; a rebuild compiles only what changed.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build=${1:-build-gpu}
cd "$here"
nvcc=${CUDACXX:-/usr/local/cuda/bin/nvcc}
[[ -x $nvcc ]] || { echo "gpu_pack.sh: no nvcc at $nvcc (set CUDACXX)" >&2; exit 2; }
# CLI11 is header-only: carry its headers into an ignored folder, as the device has no packages.
if [[ ! -d .deps/include/CLI ]]; then
  [[ -d /usr/include/CLI ]] || { echo "gpu_pack.sh: CLI11 headers not found in /usr/include/CLI (scripts/setup.sh installs them)" >&2; exit 2; }
  mkdir -p .deps/include && cp -r /usr/include/CLI .deps/include/
fi
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DCCMKIT_GPU_ONLY=ON -DCCMKIT_ENABLE_CUDA=ON \
  -DCMAKE_CUDA_COMPILER="$nvcc" -DCCMKIT_WERROR=ON -DCCMKIT_BUILD_BENCHMARKS=OFF \
  -DCCMKIT_CUDA_STATIC_RUNTIME=ON -DCCMKIT_CLI11_INCLUDE_DIR="$here/.deps/include" > /dev/null
# The binaries scripts/gpu_run.sh --prebuilt expects, at their build-tree paths.
binaries=(rmppi/bench_gpu/bench_rmppi_gpu tests/systems/test_systems_gpu tests/rmppi/test_rmppi_gpu tests/runtime/test_runtime_gpu
  tests/rmppi/test_rmppi_cuda tests/rmppi/test_diff_drive_gpu tests/ccm/test_ccm_gpu
  tests/notebooks/test_notebooks_cuda tests/racing/test_racing_gpu tests/racing/test_racing_cuda
  notebooks_cpp/ccmkit_controller_comparison notebooks_cpp/ccmkit_free_energy_bound
  notebooks_cpp/racing/ccmkit_racing)
targets=()
for b in "${binaries[@]}"; do targets+=("$(basename "$b")"); done
cmake --build "$build" -j "${CCMKIT_JOBS:-2}" --target "${targets[@]}"
rm -rf gpu-bin && mkdir -p gpu-bin gpu-pack
cp "$build/CMakeCache.txt" gpu-bin/
for b in "${binaries[@]}"; do
  mkdir -p "gpu-bin/$(dirname "$b")"
  cp "$build/$b" "gpu-bin/$b"
  strip "gpu-bin/$b"
done
rev=$(git rev-parse HEAD)
git diff --quiet HEAD -- || rev="$rev-dirty"
# written aside and moved, so a device call that carries gpu-pack meanwhile sees a whole pack
tar cJf gpu-pack/bin.tar.xz.tmp gpu-bin && echo "$rev" > gpu-pack/rev.txt.tmp
mv gpu-pack/bin.tar.xz.tmp gpu-pack/bin.tar.xz && mv gpu-pack/rev.txt.tmp gpu-pack/rev.txt
echo "gpu_pack.sh: gpu-pack/bin.tar.xz ($(du -h gpu-pack/bin.tar.xz | cut -f1)) from $rev"
