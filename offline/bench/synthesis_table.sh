#!/usr/bin/env bash
# Re-measures the synthesis of every committed metric (offline/metrics/) and the back ends side by
# side in one run, and prints the markdown table of docs/benchmarks.md (solver x system -> wall
# and CPU time, solves, iterations, lambda, condition number, certificate margin, and the margin
# of `ccmkit verify --local-search 16`).
# Usage: offline/bench/synthesis_table.sh <ccmkit binary> <output dir> [system regex]
# (the optional regex keeps only the rows whose system matches, e.g. 'cart_pendulum')
# The metric files written by the sdpa rows are the committed ones (copy them to offline/metrics/).
set -uo pipefail
ccmkit=${1:?usage: synthesis_table.sh <ccmkit binary> <output dir>}
out=${2:?usage: synthesis_table.sh <ccmkit binary> <output dir>}
only=${3:-}
mkdir -p "$out"

pvtol_args="--system pvtol --lambda 0.83 --degree 4 --bound-grid 11 --sample-eps-factor 1.5 --sample-w-lower-factor 1.005 --max-rounds 25"
runs=(
  "double_integrator sdpa --system double_integrator --lambda 0.8"
  "double_integrator dsdp --system double_integrator --lambda 0.8"
  "double_integrator ipopt --system double_integrator --lambda 0.8"
  "manchester3 sdpa --system manchester3 --lambda 0.5"
  "manchester3 dsdp --system manchester3 --lambda 0.5"
  "manchester3 ipopt --system manchester3 --lambda 0.5"
  "pvtol sdpa $pvtol_args"
  "quadrotor10 sdpa --system quadrotor10 --lambda 1.25"
  "cart_pendulum sdpa --system cart_pendulum --lambda 1.5"
  "quadrotor10 dsdp --system quadrotor10 --lambda 1.25 --time-limit 300"
  "pvtol dsdp $pvtol_args --time-limit 400"
  "pvtol(no-symmetry) sdpa $pvtol_args --no-symmetry --time-limit 600"
)

echo "| system | solver | wall [s] | CPU [s] | solves | iterations | lambda | condition | certificate margin (points) | local-search margin |"
echo "|---|---|---|---|---|---|---|---|---|---|"
for r in "${runs[@]}"; do
  read -r system solver args <<< "$r"
  if [ -n "$only" ] && ! [[ "$system" =~ $only ]]; then continue; fi
  tag=${system//[()]/_}
  file="$out/${tag}_${solver}.json"
  log="$out/${tag}_${solver}.log"
  # shellcheck disable=SC2086
  /usr/bin/time -f "%e %U" -o "$out/time.txt" "$ccmkit" synthesize $args --solver "$solver" -o "$file" > "$log" 2> "$log.err"
  read -r wall cpu < <(tail -1 "$out/time.txt")  # GNU time puts "Command exited ..." first on failure
  line=$(grep '^certified' "$log" || true)
  if [ -z "$line" ]; then
    reason=$(grep 'no certified metric' "$log.err" | head -1 | cut -c1-120)
    echo "| $system | $solver | $wall | $cpu | - | - | - | - | not certified: ${reason:-see log} | - |"
    continue
  fi
  lambda=$(sed -E 's/^certified lambda ([^,]+),.*/\1/' <<< "$line")
  cond=$(sed -E 's/.*condition number ([^,]+),.*/\1/' <<< "$line")
  margin=$(sed -E 's/.*worst margin ([^ ]+) over ([0-9]+) points.*/\1 (\2)/' <<< "$line")
  solves=$(sed -E 's/.* ([0-9]+) [a-z]+ solves.*/\1/' <<< "$line")
  its=$(sed -E 's/.*\(([0-9]+) iterations\).*/\1/' <<< "$line")
  local_margin=$("$ccmkit" verify "$file" --local-search 16 -q | sed -nE 's/^local search.*lowest margin ([^ ]+) at.*/\1/p')
  echo "| $system | $solver | $wall | $cpu | $solves | $its | $lambda | $cond | $margin | $local_margin |"
done
