#!/usr/bin/env bash
# The paper's Fig. 2 (flight patterns) for the committed time-optimal
# policies: bounding (β = 0.1, ρ* = 100) and tumbling (β = 0.1, ρ* = 200) in
# the paper. Each policy is flown deterministically from rest at the origin
# (`glider eval --out`, which also writes the CSV's .meta.json sidecar with β
# and ρ*), then drawn with `glider plot --style paper` as SVG and PNG:
#   results/figures/fig2-NAME-flight.csv, .meta.json   the flight
#   results/figures/fig2-NAME.svg, .png                 x–y with snapshots,
#                                                       passive branches, u–v
# Usage: scripts/paper-fig2.sh [NAME ...]  (default: time-b0.1-r100 time-b0.1-r200)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -p trainer --bin glider
G=target/release/glider
OUT=results/figures
mkdir -p "$OUT"
NAMES=${*:-time-b0.1-r100 time-b0.1-r200}
for NAME in $NAMES; do
    "$G" eval --policy "policies/$NAME.policy" --out "$OUT/fig2-$NAME-flight.csv" \
        | tee "$OUT/fig2-$NAME-eval.txt"
    for EXT in svg png; do
        "$G" plot --trajectory "$OUT/fig2-$NAME-flight.csv" --style paper \
            --snapshots 4 --passive-branches 4 --uv \
            --title "policies/$NAME.policy: $(cat "$OUT/fig2-$NAME-eval.txt")" \
            --out "$OUT/fig2-$NAME.$EXT"
    done
done
