#!/usr/bin/env bash
# Installs the Debian packages ccmkit needs (only those missing), then configures and builds.
# Usage: [CCMKIT_BUILD_TARGETS="t1 t2"] scripts/setup.sh <build-dir> [extra cmake arguments...] [--configure-only]
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build=${1:-"$here/build"}
shift || true

packages=(build-essential cmake pkg-config libeigen3-dev catch2 coinor-libipopt-dev libnlopt-dev
          libnlopt-cxx-dev libceres-dev nlohmann-json3-dev libcli11-dev gnuplot-nox libbenchmark-dev
          doxygen python3 openmpi-bin libopenmpi-dev
          pybind11-dev python3-dev python3-numpy python3-pytest python3-hypothesis python3-matplotlib clang libclang-rt-14-dev
          libxsimd-dev libdsdp-dev libsdpa-dev)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "[setup] installing: ${missing[*]}"
  sudo_cmd=()
  [ "$(id -u)" -ne 0 ] && sudo_cmd=(sudo)
  export DEBIAN_FRONTEND=noninteractive
  if ! "${sudo_cmd[@]}" apt-get install -y --no-install-recommends "${missing[@]}"; then
    "${sudo_cmd[@]}" apt-get update
    "${sudo_cmd[@]}" apt-get install -y --no-install-recommends "${missing[@]}"
  fi
fi

cuda_args=()
if [ -x /usr/local/cuda/bin/nvcc ] && ! command -v nvcc >/dev/null; then
  cuda_args=(-DCMAKE_CUDA_COMPILER=/usr/local/cuda/bin/nvcc)
fi
jobs=$(nproc 2>/dev/null || echo 2)
configure_only=0
if [ $# -gt 0 ] && [ "${!#}" = --configure-only ]; then
  configure_only=1
  set -- "${@:1:$(($# - 1))}"
fi
cmake -S "$here" -B "$build" -DCMAKE_BUILD_TYPE=Release -DCCMKIT_WERROR=ON "${cuda_args[@]}" "$@"
# --configure-only (as the last argument): install and configure, build nothing (the caller picks
# the targets). CCMKIT_BUILD_TARGETS (space-separated) builds only those targets and what they need.
if [ "$configure_only" = 1 ]; then
  :
elif [ -n "${CCMKIT_BUILD_TARGETS:-}" ]; then
  read -ra targets <<< "$CCMKIT_BUILD_TARGETS"
  cmake --build "$build" -j"$jobs" --target "${targets[@]}"
else
  cmake --build "$build" -j"$jobs"
fi
