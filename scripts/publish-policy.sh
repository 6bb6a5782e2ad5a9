#!/usr/bin/env bash
# Copies a training run's logs next to its policy under policies/ and draws
# its figures: policies/NAME.csv (episodes), NAME-evals.csv, NAME-flight.csv
# (deterministic flight from the origin), NAME-learning.svg, NAME-flight.svg.
# Usage: scripts/publish-policy.sh GLIDER_BINARY RUN_DIR NAME SEED
# (policies/NAME.policy must already be there.) FORMATS="svg png" also draws
# each figure as PNG (default: svg only); eval also writes NAME-flight.meta.json.
set -euo pipefail
cd "$(dirname "$0")/.."
G=$1 RUN=$2 NAME=$3 SEED=$4
cp "$RUN/episodes.csv" "policies/$NAME.csv"
cp "$RUN/evals.csv" "policies/$NAME-evals.csv"
"$G" --force eval --policy "policies/$NAME.policy" --out "policies/$NAME-flight.csv"
for EXT in ${FORMATS:-svg}; do
    "$G" --force plot --training "policies/$NAME.csv" --out "policies/$NAME-learning.$EXT" \
        --title "$NAME: stochastic training landings (seed $SEED)"
    "$G" --force plot --trajectory "policies/$NAME-flight.csv" --out "policies/$NAME-flight.$EXT" \
        --title "$NAME: deterministic flight from the origin"
done
