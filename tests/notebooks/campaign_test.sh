#!/usr/bin/env bash
# Campaign tests of a comparison program (ctest, tests/notebooks/CMakeLists.txt):
#   campaign_test.sh mpi    <program> <workdir> <mpi-built ON|OFF> <mpirun> -- <program args>
#     one process vs `mpirun -np 2 --oversubscribe`: the merged CSV files and report.md byte for byte
#     (exit 77, ctest's "skipped", with the reason when the program was built without MPI);
#   campaign_test.sh resume <program> <workdir> -- <program args>
#     a run interrupted with SIGINT (exit 130) after some seeds were recorded, plus a truncated line appended to its
#     record file (a write in flight), then --resume: the same outputs as an uninterrupted run; and
#     --shard 0/2 + 1/2 + --merge: the same outputs again; and --report-only on the finished run: the
#     same outputs re-rendered from its spec.txt and records.
set -u
mode=$1 program=$2 work=$3
shift 3
mpi_built=OFF mpirun=
if [ "$mode" = mpi ]; then mpi_built=$1 mpirun=$2; shift 2; fi
[ "${1:-}" = -- ] && shift
args=("$@")

fail() { echo "FAIL: $*"; exit 1; }
# The outputs that must agree: every CSV file and the report (the .gp scripts name their own folder,
# the PNGs are gnuplot's).
same_outputs() {
  local a=$1 b=$2 n=0
  for f in "$a"/*.csv "$a"/report.md; do
    [ -f "$f" ] || fail "$f missing"
    cmp "$f" "$b/$(basename "$f")" || fail "$(basename "$f") differs between $a and $b"
    n=$((n + 1))
  done
  echo "  $n files identical ($a vs $b)"
}
# Recorded seeds: complete (newline-terminated) lines only. A kill can land in the middle of a
# write, and --resume drops such a partial line, so counting it would make the check below flaky.
records() {
  local n=0 f
  for f in "$1"/campaign/*.records; do
    [ -f "$f" ] || continue
    n=$((n + $(head -n "$(wc -l < "$f")" "$f" | grep -c $'^[0-9]')))
  done
  echo "$n"
}

rm -rf "$work" && mkdir -p "$work" || exit 1
cd "$work" || exit 1
"$program" "${args[@]}" -q --out one > one.log 2>&1 || { cat one.log; fail "the single-process run failed"; }

if [ "$mode" = mpi ]; then
  if [ "$mpi_built" != ON ]; then echo "SKIP: built without MPI (CCMKIT_ENABLE_MPI=OFF)"; exit 77; fi
  if [ ! -x "$mpirun" ]; then echo "SKIP: no mpirun ($mpirun)"; exit 77; fi
  export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_rmaps_base_oversubscribe=1
  "$mpirun" -np 2 --oversubscribe "$program" "${args[@]}" -q --out two > two.log 2>&1 || { cat two.log; fail "mpirun -np 2 failed"; }
  [ -f two/campaign/rank0-of-2.records ] && [ -f two/campaign/rank1-of-2.records ] || fail "no record file per rank"
  same_outputs one two
  echo "PASS: mpirun -np 2 gives the same bytes as one process"
  exit 0
fi

# resume: SIGINT once at least 3 seeds are recorded (a crash's half-written line is simulated below).
total=$(records one)
# --report-only re-renders the finished campaign from spec.txt and its records alone: the same bytes.
mkdir -p rendered && cp one/*.csv one/report.md rendered/ || fail "no outputs to copy"
"$program" --report-only one > report_only.log 2>&1 || { cat report_only.log; fail "--report-only failed"; }
same_outputs rendered one
echo "PASS: --report-only re-renders the same bytes"
"$program" "${args[@]}" -q --out killed > killed.log 2>&1 &
pid=$!
for _ in $(seq 1 600); do
  [ "$(records killed)" -ge 3 ] && break
  kill -0 "$pid" 2>/dev/null || break
  sleep 0.05
done
# Ctrl-C (SIGINT): the program stops at its next poll and exits 130 (install_signal_interrupt).
kill -INT "$pid" 2>/dev/null
for _ in $(seq 1 600); do kill -0 "$pid" 2>/dev/null || break; sleep 0.05; done
if kill -0 "$pid" 2>/dev/null; then kill -9 "$pid"; fail "the run ignored SIGINT for 30 s"; fi
wait "$pid"
rc=$?
[ "$rc" -eq 130 ] || { cat killed.log; fail "exit status $rc after SIGINT, expected 130"; }
grep -q "interrupted" killed.log || { cat killed.log; fail "no 'interrupted' message after SIGINT"; }
done_before=$(records killed)
echo "  interrupted (SIGINT, exit 130) after $done_before of $total seeds"
[ "$done_before" -lt "$total" ] || fail "the run finished before the kill (make the test's runs longer)"
[ ! -f killed/report.md ] || fail "a killed run left a report"
# A write in flight when the process died: a truncated last line, which --resume must cut off.
file=$(ls killed/campaign/*.records | head -1)
printf '%s\t1 0 0 1' "$((total - 1))" >> "$file"
"$program" "${args[@]}" -q --resume --out killed > resumed.log 2>&1 || { cat resumed.log; fail "--resume failed"; }
grep -q "$done_before from records" resumed.log || { cat resumed.log; fail "--resume did not reuse the $done_before recorded seeds"; }
same_outputs one killed
# Job array: two shards (one of them resumed after a kill would be the same), then --merge.
"$program" "${args[@]}" -q --out shards --shard 1/2 > s1.log 2>&1 || { cat s1.log; fail "--shard 1/2 failed"; }
"$program" "${args[@]}" -q --out shards --merge > m0.log 2>&1 && fail "--merge with a missing shard succeeded"
"$program" "${args[@]}" -q --out shards --shard 0/2 > s0.log 2>&1 || { cat s0.log; fail "--shard 0/2 failed"; }
"$program" "${args[@]}" -q --out shards --merge > m.log 2>&1 || { cat m.log; fail "--merge failed"; }
same_outputs one shards
echo "PASS: kill + --resume and --shard + --merge give the same bytes as an uninterrupted run"
