#!/usr/bin/env bash
# The issue-4 seed study: the default configuration, β = 0.1, ρ* = 200,
# time- and energy-optimal, seeds 1 2 3, each run stopped after MINUTES of
# wall-clock (MINUTES, default 30; the energy runs ENERGY_MINUTES, default
# MINUTES). One run at a time: each has the whole 2-core machine (the
# default config splits every gradient step over 2 threads). Then
# `glider study` per objective:
#   results/seed-study/OBJ.md     table: first evaluation within tolerance /
#                                 at the figure (wall s, episode), best flight
#   results/seed-study/OBJ.json   the same, with the learning curves
#   results/seed-study/OBJ.svg    learning curves of the three seeds
# Run directories: runs/study/OBJ-sSEED (a killed study resumes them).
# The committed policies are published from the study: time-optimal from
# seed $TIME_SEED (default 3, the run whose best flight is within the landing
# tolerance with the least T), energy-optimal from seed $ENERGY_SEED
# (default 2, the least E):
#   policies/OBJ-b0.1-r200.policy, .json (evaluation), .csv (episodes),
#   -evals.csv, -flight.csv, -learning.svg, -flight.svg
# Each run is deterministic in its step count: `glider train --objective OBJ
# --seed S --keep-best --steps N` with N the env_steps of its JSON gives the
# same policy file, bit for bit, on any machine.
# Only the publishing step: PUBLISH_ONLY=1 scripts/seed-study.sh
#
# Usage: scripts/seed-study.sh [MINUTES]
set -euo pipefail
cd "$(dirname "$0")/.."
MINUTES=${1:-30}
ENERGY_MINUTES=${ENERGY_MINUTES:-$MINUTES}
cargo build --release -p trainer --bin glider
OUT=results/seed-study
mkdir -p runs/study "$OUT"
# One binary for the whole study, even if the tree is rebuilt meanwhile.
G=runs/study/glider
[[ -x "$G" && -f runs/study/time-s1/config.toml ]] || cp target/release/glider "$G"

one() {
  local OBJ=$1 SEED=$2 RUN=runs/study/$1-s$2 M=$MINUTES
  [[ $OBJ == energy ]] && M=$ENERGY_MINUTES
  if [[ -f "$RUN/checkpoint.bin" ]]; then
    "$G" train --resume "$RUN" --keep-best --minutes "$M" --steps 1000000000
  else
    "$G" train --objective "$OBJ" --beta 0.1 --rho 200 --seed "$SEED" --keep-best \
      --minutes "$M" --steps 1000000000 \
      --out "$RUN/$OBJ.policy" --run-dir "$RUN"
  fi
}

TIME_SEED=${TIME_SEED:-3}
ENERGY_SEED=${ENERGY_SEED:-2}
for OBJ in ${OBJECTIVES:-time energy}; do
  for SEED in 1 2 3; do
    [[ -n "${PUBLISH_ONLY:-}" ]] && break
    one "$OBJ" "$SEED" > "runs/study/$OBJ-s$SEED.log" 2>&1
    tail -n 1 "runs/study/$OBJ-s$SEED.log"
  done
done

for OBJ in time energy; do
  [[ -n "${PUBLISH_ONLY:-}" ]] && break
  "$G" study --run runs/study/$OBJ-s1 --run runs/study/$OBJ-s2 --run runs/study/$OBJ-s3 \
    --json "$OUT/$OBJ.json" --svg "$OUT/$OBJ.svg" \
    --title "$OBJ-optimal, default config, seeds 1-3: stochastic training landings" \
    | tee "$OUT/$OBJ.md"
done

for OBJ in time energy; do
  if [[ $OBJ == time ]]; then S=$TIME_SEED; else S=$ENERGY_SEED; fi
  RUN=runs/study/$OBJ-s$S NAME=$OBJ-b0.1-r200
  cp "$RUN/$OBJ.policy" "policies/$NAME.policy"
  cp "$RUN/$OBJ.json" "policies/$NAME.json"
  scripts/publish-policy.sh "$G" "$RUN" "$NAME" "$S"
done
