#!/usr/bin/env bash
# Paired wall-clock of the evaluation's validation skip (issue 20): copies of
# one run directory (a run whose best is already perfect on the validation
# set, e.g. runs/speed/mem14-skip/time-s2) resumed for the same env steps
# with and without `--eval-all`, alternating, REPS times. The two resumed
# runs train the same bits; only the evaluations' wall-clock differs.
# Usage: [REPS=4] [STEPS=150000] scripts/eval-skip-bench.sh RUN_DIR
set -euo pipefail
cd "$(dirname "$0")/.."
SRC=${1:?usage: scripts/eval-skip-bench.sh RUN_DIR}
REPS=${REPS:-4}
STEPS=${STEPS:-150000}
G=${GLIDER:-target/release/glider}
W=$(mktemp -d)
trap 'rm -rf "$W"' EXIT
wall() { python3 -c "import json,sys;print(json.load(open(sys.argv[1]))['wall_s'])" "$1/run.json"; }
for rep in $(seq 1 "$REPS"); do
  for mode in all skip; do
    D=$W/$mode-$rep
    cp -r "$SRC" "$D"
    s0=$(tail -n 1 "$D/episodes.csv" | cut -d, -f2)
    w0=$(wall "$D")
    extra=()
    [[ $mode == all ]] && extra=(--eval-all)
    "$G" train --resume "$D" --steps $((s0 + STEPS)) --out "$D/p.policy" "${extra[@]}" > "$D.log" 2>&1
    skipped=$(awk -F, -v e="$(tail -n 1 "$SRC/episodes.csv" | cut -d, -f1)" 'NR > 1 && $1 > e { n++; if ($10 == 0) k++ } END { printf "%d of %d", k, n }' "$D/evals.csv")
    echo "$mode rep $rep: $(python3 -c "print(round($(wall "$D") - $w0, 1))") s of training wall-clock; validation sets skipped: $skipped"
  done
done
