#!/usr/bin/env bash
# The issue-14 comparison of paper Fig. 7: Racer, NAF and PPO on the
# time-optimal task (β = 0.1, ρ* = 200), seeds 1 2 3, each run stopped after
# MINUTES of wall-clock (default 30), one run at a time (each has the whole
# 2-core machine; every algorithm splits its batches over 2 threads). Then
# `glider study` over the nine runs:
#   results/algorithms/OBJ.md          table (first evaluation within tolerance
#                                      / at the figure, best flight) and curves
#   results/algorithms/OBJ.json        the same, machine-readable
#   results/algorithms/OBJ-landings.svg  Fig. 7: per run, the training landings
#                                      x_T in bins per 100 episodes, x_G marked
# Run directories: runs/algorithms/OBJ-ALGO-sSEED (a killed study resumes
# them: rerun the script). OBJECTIVES="time energy" adds the energy task.
#
# Usage: scripts/algorithms-study.sh [MINUTES]
set -euo pipefail
cd "$(dirname "$0")/.."
MINUTES=${1:-30}
"${CARGO:-cargo}" build --release -p trainer --bin glider
OUT=results/algorithms
mkdir -p runs/algorithms "$OUT"
# One binary for the whole study, even if the tree is rebuilt meanwhile.
G=runs/algorithms/glider
[[ -x "$G" ]] || cp target/release/glider "$G"

one() {
  local OBJ=$1 ALGO=$2 SEED=$3 RUN=runs/algorithms/$1-$2-s$3
  if [[ -f "$RUN/checkpoint.bin" ]]; then
    "$G" train --resume "$RUN" --keep-best --minutes "$MINUTES" --steps 1000000000
  else
    "$G" train --algo "$ALGO" --objective "$OBJ" --beta 0.1 --rho 200 --seed "$SEED" \
      --keep-best --minutes "$MINUTES" --steps 1000000000 \
      --out "$RUN/$OBJ-$ALGO.policy" --run-dir "$RUN"
  fi
}

for OBJ in ${OBJECTIVES:-time}; do
  RUNS=()
  for ALGO in racer naf ppo; do
    for SEED in 1 2 3; do
      RUN=runs/algorithms/$OBJ-$ALGO-s$SEED
      # A finished run (its policy written after MINUTES) is not redone.
      if [[ ! -f "$RUN/$OBJ-$ALGO.policy" ]]; then
        one "$OBJ" "$ALGO" "$SEED" > "$RUN.log" 2>&1
        tail -n 1 "$RUN.log"
      fi
      RUNS+=(--run "$RUN")
    done
  done
  "$G" study "${RUNS[@]}" --json "$OUT/$OBJ.json" --landings-svg "$OUT/$OBJ-landings.svg" \
    --title "$OBJ-optimal, Racer / NAF / PPO, seeds 1-3" | tee "$OUT/$OBJ.md"
done
