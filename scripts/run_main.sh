#!/usr/bin/env bash
# Sets up, builds and runs ccmkit's main job with its embedded defaults; results go to ./out/.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
"$here/scripts/setup.sh" "$here/build"
out=${CCMKIT_OUT:-"$here/out"}
mkdir -p "$out"
"$here/build/notebooks_cpp/ccmkit_main_job" --out "$out" "$@"
