#!/usr/bin/env bash
# Trains the committed policies with the default Racer configuration
# (β = 0.1, ρ* = 200, seed $SEED), time- then energy-optimal, one run at a
# time (each splits its gradient steps over the machine's 2 cores; runs that
# share the cores slow each other down), and writes for each objective OBJ:
#   policies/OBJ-b0.1-r200.policy       the exported actor (policy-runtime format)
#   policies/OBJ-b0.1-r200.json         its deterministic evaluation from the origin
#   policies/OBJ-b0.1-r200.csv          the per-episode training log
#   policies/OBJ-b0.1-r200-evals.csv    the periodic deterministic evaluations
#   policies/OBJ-b0.1-r200-flight.csv   the exported policy's flight from the origin
#   policies/OBJ-b0.1-r200-learning.svg, -flight.svg   learning curve, flight
#
# Usage: SEED=1 scripts/train-policies.sh [glider train options...]
#   e.g. scripts/train-policies.sh --steps 1500000   (bit-reproducible)
#        scripts/train-policies.sh --minutes 30      (stops on the clock)
# A killed run continues with: scripts/train-policies.sh (same options): an
# existing run directory is resumed from its last checkpoint. The committed
# policies exist, so replacing them needs glider's --force:
#   scripts/train-policies.sh --force --steps 1500000
set -euo pipefail
cd "$(dirname "$0")/.."
SEED=${SEED:-1}
cargo build --release -p trainer --bin glider
G=target/release/glider
mkdir -p policies runs

train() {
  local OBJ=$1; shift
  local NAME=$OBJ-b0.1-r200 RUN=runs/$OBJ-b0.1-r200-s$SEED
  if [[ -f "$RUN/checkpoint.bin" ]]; then
    "$G" train --resume "$RUN" --keep-best "$@"
  else
    "$G" train --objective "$OBJ" --beta 0.1 --rho 200 --seed "$SEED" \
      --keep-best --out "policies/$NAME.policy" --run-dir "$RUN" "$@"
  fi
  scripts/publish-policy.sh "$G" "$RUN" "$NAME" "$SEED"
}

for OBJ in time energy; do
  train "$OBJ" "$@" > "runs/$OBJ-s$SEED.log" 2>&1
  tail -n 1 "runs/$OBJ-s$SEED.log"
done
