#!/usr/bin/env bash
# The issue-14 comparison of paper Fig. 7: Racer, NAF and PPO on the
# time-optimal task (β = 0.1, ρ* = 200), seeds 1 2 3, each run stopped after
# MINUTES of wall-clock (default 30). JOBS runs at a time (default 2, the
# cores of the reference machine), each with cores / JOBS threads: two
# 1-thread runs side by side train faster than one 2-thread run on 2 cores
# (docs/racer-config.md). Then `glider study` over the nine runs:
#   results/algorithms/OBJ.md          table (episodes / wall-clock to a
#                                      rolling mean |x_T − 100| < 1, share of
#                                      the last 1000 landings within ±1,
#                                      best flight) and curves
#   results/algorithms/OBJ.json        the same, machine-readable
#   results/algorithms/OBJ-landings.svg  Fig. 7: per run, the training landings
#                                      x_T in bins per 100 episodes, x_G marked
#   results/algorithms/OBJ-landings-5000.svg  the same over the first 5000
#                                      episodes of every run, bins of 50
#   results/algorithms/runs/RUN/       each finished run's CSV logs, run.json
#                                      and policy (what the study reads)
# Before committing: OUT_OF_TREE=results/algorithms scripts/lean-results.sh
# (the raw CSV logs leave the tree, listed with their SHA-256 in LOGS.md).
# Run directories: runs/algorithms/OBJ-ALGO-sSEED (a killed study resumes
# them: rerun the script). OBJECTIVES="time energy" adds the energy task.
#
# Usage: [JOBS=2] [OBJECTIVES=time] scripts/algorithms-study.sh [MINUTES]
set -euo pipefail
cd "$(dirname "$0")/.."
MINUTES=${1:-30}
JOBS=${JOBS:-2}
CORES=$(nproc)
THREADS=$(( CORES / JOBS > 0 ? CORES / JOBS : 1 ))
"${CARGO:-cargo}" build --release -p trainer --bin glider
OUT=results/algorithms
mkdir -p runs/algorithms "$OUT/runs"
# One binary for the whole study, even if the tree is rebuilt meanwhile.
G=runs/algorithms/glider
[[ -x "$G" ]] || cp target/release/glider "$G"

one() {
  local OBJ=$1 ALGO=$2 SEED=$3 RUN=runs/algorithms/$1-$2-s$3
  if [[ -f "$RUN/checkpoint.bin" ]]; then
    "$G" train --resume "$RUN" --keep-best --minutes "$MINUTES" --steps 1000000000 \
      --threads "$THREADS"
  else
    "$G" train --algo "$ALGO" --objective "$OBJ" --beta 0.1 --rho 200 --seed "$SEED" \
      --keep-best --minutes "$MINUTES" --steps 1000000000 --threads "$THREADS" \
      --out "$RUN/$OBJ-$ALGO.policy" --run-dir "$RUN"
  fi
  # What the study reads, kept under results/ (the checkpoint is not).
  local KEEP=$OUT/runs/$OBJ-$ALGO-s$SEED
  mkdir -p "$KEEP"
  cp "$RUN"/{config.toml,episodes.csv,evals.csv,run.json} "$RUN/$OBJ-$ALGO.policy" "$KEEP/"
  [[ -f "$RUN/$OBJ-$ALGO.json" ]] && cp "$RUN/$OBJ-$ALGO.json" "$KEEP/"
}

for OBJ in ${OBJECTIVES:-time}; do
  RUNS=()
  # Seed-major order: each pair of runs side by side mixes algorithms, so a
  # slow moment of the machine does not fall on one algorithm only.
  for SEED in 1 2 3; do
    for ALGO in racer naf ppo; do
      RUN=runs/algorithms/$OBJ-$ALGO-s$SEED
      RUNS+=(--run "$OUT/runs/$OBJ-$ALGO-s$SEED")
      # A finished run (its results copied) is not redone.
      [[ -f "$OUT/runs/$OBJ-$ALGO-s$SEED/run.json" ]] && continue
      while (( $(jobs -rp | wc -l) >= JOBS )); do wait -n; done
      ( one "$OBJ" "$ALGO" "$SEED" > "$RUN.log" 2>&1
        echo "$OBJ-$ALGO-s$SEED: $(tail -n 1 "$RUN.log")" ) &
    done
  done
  wait
  "$G" study "${RUNS[@]}" --json "$OUT/$OBJ.json" --landings-svg "$OUT/$OBJ-landings.svg" \
    --title "$OBJ-optimal, Racer / NAF / PPO, seeds 1-3" | tee "$OUT/$OBJ.md"
  "$G" study "${RUNS[@]}" --landings-svg "$OUT/$OBJ-landings-5000.svg" \
    --landings-episodes 5000 --landings-block 50 > /dev/null
done
