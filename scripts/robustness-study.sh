#!/usr/bin/env bash
# The robustness study of the committed policies (paper Fig. 4) into
# results/robustness/: for each policy, 10^4 flights per σ from the origin
# (Fig. 4b), the nominal flights from the paper's unseen starts x0 = −40 … 40
# (Fig. 4a), 1000 flights from the training start distribution (seed apart
# from training), and the MAV disturbances. flights.csv files over 2 MB are
# not kept (rerun the command to get them).
# Usage: scripts/robustness-study.sh [NAME ...] (default: the four committed
# β = 0.1, ρ* = 200 policies, policies/NAME.policy).
set -euo pipefail
cd "$(dirname "$0")/.."
FLIGHTS=${FLIGHTS:-10000}
cargo build --release -p trainer --bin glider
glider=target/release/glider
out=results/robustness
mkdir -p "$out"
for name in ${*:-time-b0.1-r200 energy-b0.1-r200 time-b0.1-r200-robust time-b0.1-r200-precise}; do
  policy=policies/$name.policy
  while read -r tag args; do
    dir=$out/$name-$tag
    rm -rf "$dir"
    echo "== $dir: glider robustness --policy $policy $args --out $dir"
    # shellcheck disable=SC2086
    "$glider" robustness --policy "$policy" $args --out "$dir"
    echo "glider robustness --policy $policy $args --out $dir" > "$dir/command.txt"
    if [ "$(stat -c %s "$dir/flights.csv")" -gt 2000000 ]; then rm "$dir/flights.csv"; fi
  done <<LIST
origin --starts origin --sigma 0,0.1,0.2,0.4 --flights $FLIGHTS
paper --starts paper --sigma 0,0.1 --flights 1700
train --starts train --sigma 0 --flights 1000
mav --starts origin --sigma 0 --obs-noise 0.01,0.05 --delay 1 --quantize 8,4 --flights 1000
LIST
done
