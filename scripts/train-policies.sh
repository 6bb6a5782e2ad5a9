#!/usr/bin/env bash
# Trains the committed policies with the default Racer configuration
# (β = 0.1, ρ* = 200) and writes, for each objective:
#   policies/OBJ-b0.1-r200.policy   the exported actor (policy-runtime format)
#   policies/OBJ-b0.1-r200.json     its deterministic evaluation from the origin
#   policies/OBJ-b0.1-r200.csv      the per-episode training log
#   policies/OBJ-b0.1-r200-evals.csv  the periodic deterministic evaluations
#   policies/OBJ-b0.1-r200-learning.svg / -flight.svg   learning curve, flight
#
# Usage: scripts/train-policies.sh [STEPS] [SEED]
#   STEPS  environment steps per run (default: the trainer's default)
#   SEED   seed (default 1)
# Runs are niced; a killed run continues with
#   glider train --resume runs/OBJ-b0.1-r200-sSEED
set -euo pipefail
cd "$(dirname "$0")/.."
STEPS=${1:-}
SEED=${2:-1}
cargo build --release -p trainer --bin glider
G=target/release/glider
mkdir -p policies
for OBJ in time energy; do
  NAME=$OBJ-b0.1-r200
  RUN=runs/$NAME-s$SEED
  ARGS=(train --objective "$OBJ" --beta 0.1 --rho 200 --seed "$SEED" --keep-best
        --out "policies/$NAME.policy" --run-dir "$RUN")
  if [[ -n "$STEPS" ]]; then ARGS+=(--steps "$STEPS"); fi
  if [[ -f "$RUN/checkpoint.bin" ]]; then
    RARGS=(train --resume "$RUN")
    if [[ -n "$STEPS" ]]; then RARGS+=(--steps "$STEPS"); fi
    nice -n 10 "$G" "${RARGS[@]}"
  else
    nice -n 10 "$G" "${ARGS[@]}"
  fi
  cp "$RUN/episodes.csv" "policies/$NAME.csv"
  cp "$RUN/evals.csv" "policies/$NAME-evals.csv"
  "$G" eval --policy "policies/$NAME.policy" --out "$RUN/flight.csv"
  "$G" plot --training "policies/$NAME.csv" --out "policies/$NAME-learning.svg" \
      --title "$NAME: training landings (seed $SEED)"
  "$G" plot --trajectory "$RUN/flight.csv" --out "policies/$NAME-flight.svg" \
      --title "$NAME: deterministic flight from the origin"
done
