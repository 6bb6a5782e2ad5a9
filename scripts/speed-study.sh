#!/usr/bin/env bash
# The issue-20 study: wall-clock to the paper's figures for one training
# configuration, β = 0.1, ρ* = 200, time- and energy-optimal, seeds 1 2 3,
# each run stopped after MINUTES of wall-clock (default 30), with the
# selection on held-out starts (--keep-best scores on the validation set).
# JOBS runs at a time (default 1: each run has the whole 2-core machine and
# `threads` of its config, e.g. 2); `glider study` per objective then gives
# the first evaluation within tolerance, at the figure (T ≤ 121 / E ≤ 4.5)
# at the stricter figure (T ≤ 116 / E ≤ 0.7), at the figure with all 32
# validation flights perching too (--val-share 1), and the best flight:
#   results/speed/NAME/OBJ.md, OBJ.json, OBJ-strict.md, OBJ-strict.json,
#   OBJ-val.md, OBJ-val.json
#   results/speed/NAME/runs/OBJ-sSEED/   config.toml, CSV logs, run.json,
#                                        the policy and its report
# Before committing: OUT_OF_TREE=results/speed scripts/lean-results.sh (the
# raw CSV logs leave the tree, listed with their SHA-256 in LOGS.md).
# Run directories: runs/speed/NAME/OBJ-sSEED (a killed study resumes them:
# rerun the script; a finished run is not redone).
#
# CONTINUE=1: also resume the finished runs, to MINUTES in all (e.g. a
# 4-minute study continued to 8; commit the shorter study's results first,
# they are overwritten).
#
# EVAL_EVERY (default 10): `glider train --eval-every` of a fresh run (a
# resume keeps its run's).
#
# Usage: [JOBS=1] [OBJECTIVES="time energy"] [EVAL_EVERY=10] [CONTINUE=1] scripts/speed-study.sh NAME CONFIG.toml [MINUTES]
#   NAME         a name for the configuration (e.g. default, lockstep)
#   CONFIG.toml  a `glider train --config` file ("" for the defaults)
set -euo pipefail
cd "$(dirname "$0")/.."
NAME=${1:?usage: scripts/speed-study.sh NAME CONFIG.toml [MINUTES]}
CONFIG=${2-}
MINUTES=${3:-30}
JOBS=${JOBS:-1}
EVAL_EVERY=${EVAL_EVERY:-10}
[[ -z "$CONFIG" || -f "$CONFIG" ]] || { echo "error: no config file $CONFIG" >&2; exit 2; }
"${CARGO:-cargo}" build --release -p trainer --bin glider
OUT=results/speed/$NAME
RUNS=runs/speed/$NAME
mkdir -p "$RUNS" "$OUT/runs"
G=$RUNS/glider
[[ -x "$G" ]] || cp target/release/glider "$G"
[[ -n "$CONFIG" ]] && cp "$CONFIG" "$OUT/config.toml"

one() {
  local OBJ=$1 SEED=$2 RUN=$RUNS/$1-s$2
  if [[ -f "$RUN/checkpoint.bin" ]]; then
    "$G" train --resume "$RUN" --keep-best --minutes "$MINUTES" --steps 1000000000
  else
    local CFG=()
    [[ -n "$CONFIG" ]] && CFG=(--config "$CONFIG")
    "$G" train "${CFG[@]}" --objective "$OBJ" --beta 0.1 --rho 200 --seed "$SEED" \
      --keep-best --minutes "$MINUTES" --steps 1000000000 --eval-every "$EVAL_EVERY" \
      --out "$RUN/$OBJ.policy" --run-dir "$RUN"
  fi
  local KEEP=$OUT/runs/$OBJ-s$SEED
  mkdir -p "$KEEP"
  cp "$RUN"/{config.toml,episodes.csv,evals.csv,run.json} "$RUN/$OBJ.policy" "$KEEP/"
  [[ -f "$RUN/$OBJ.json" ]] && cp "$RUN/$OBJ.json" "$KEEP/"
  return 0
}

for OBJ in ${OBJECTIVES:-time energy}; do
  for SEED in 1 2 3; do
    [[ -z "${CONTINUE:-}" && -f "$OUT/runs/$OBJ-s$SEED/run.json" ]] && continue
    while (( $(jobs -rp | wc -l) >= JOBS )); do wait -n; done
    ( one "$OBJ" "$SEED" > "$RUNS/$OBJ-s$SEED.log" 2>&1
      echo "$NAME $OBJ-s$SEED: $(tail -n 1 "$RUNS/$OBJ-s$SEED.log")" ) &
  done
done
wait

for OBJ in ${OBJECTIVES:-time energy}; do
  ARGS=()
  for SEED in 1 2 3; do ARGS+=(--run "$OUT/runs/$OBJ-s$SEED"); done
  if [[ $OBJ == time ]]; then STRICT=116; else STRICT=0.7; fi
  "$G" study "${ARGS[@]}" --json "$OUT/$OBJ.json" --svg "$OUT/$OBJ.svg" \
    --title "$NAME: $OBJ-optimal, seeds 1-3" | tee "$OUT/$OBJ.md"
  "$G" study "${ARGS[@]}" --max-cost "$STRICT" --json "$OUT/$OBJ-strict.json" \
    | tee "$OUT/$OBJ-strict.md"
  # The same figure with every validation flight perching (within 1 and 5°).
  "$G" study "${ARGS[@]}" --val-share 1 --json "$OUT/$OBJ-val.json" | tee "$OUT/$OBJ-val.md"
done
