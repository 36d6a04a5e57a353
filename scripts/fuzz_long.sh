#!/usr/bin/env bash
# A documented long fuzzing run (docs/reliability.md, section 4): one libFuzzer target of a
# CCMKIT_BUILD_FUZZERS build for a number of executions (default 10^6), on a scratch corpus seeded
# with the committed one, with libFuzzer's final statistics and the wall time in a log.
#   scripts/fuzz_long.sh <build-fuzz dir> <target> [runs] [log] [extra libFuzzer flags...]
# (e.g. -max_len=256 for fuzz_settings, whose harness reads fewer than 200 bytes: longer inputs only
# cost libFuzzer mutation time).
# New inputs that libFuzzer keeps stay in <build-fuzz>/corpus_long/<target> (not in the source
# tree); crash, timeout and leak reproducers go to <build-fuzz>/artifacts/<target>/.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build=${1:?usage: fuzz_long.sh <build-fuzz dir> <target> [runs] [log]}
target=${2:?usage: fuzz_long.sh <build-fuzz dir> <target> [runs] [log]}
runs=${3:-1000000}
log=${4:-$build/fuzz_long_$target.log}
shift $(( $# < 4 ? $# : 4 ))
bin=$(find "$build" -type f -name "$target" -perm -u+x | head -1)
[[ -n $bin ]] || { echo "fuzz_long: no executable '$target' under $build (build it first)" >&2; exit 2; }
work="$build/corpus_long/$target"
artifacts="$build/artifacts/$target/"
mkdir -p "$work" "$artifacts"
raw="$log.raw"
start=$(date +%s)
set +e
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
  "$bin" -runs="$runs" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 -artifact_prefix="$artifacts" "$@" \
  "$work" "$here/fuzz/corpus/$target" > "$raw" 2>&1
rc=$?
set -e
{
  echo "# $target: $runs runs requested${*:+ ($*)}, $(date -u +%FT%TZ), commit $(git -C "$here" rev-parse --short HEAD 2>/dev/null || echo unknown)"
  grep -E "INITED|DONE|ERROR|SUMMARY|^stat::|Done [0-9]+ runs" "$raw" || true
  echo "exit=$rc wall_s=$(( $(date +%s) - start ))"
} > "$log"
cat "$log"
exit "$rc"
