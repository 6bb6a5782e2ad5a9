#!/usr/bin/env bash
# Retries the cells of a sweep (default results/sweep/) that finished outside
# the landing tolerance (0.1 and 1°, from the sweep's summary.json, so run
# `glider sweep collect` on it first) with another budget or config, each in
# its own one-cell sweep directory $OUT/NAME/ (default results/sweep-retry/),
# $JOBS (default 2) at a time with $THREADS (default 1) threads each, then
# `glider sweep collect` on each. The sweep itself is left as it is: its
# table keeps the default config's verdict, the retries say what else was
# tried.
#
# Defaults: $STEPS 4,800,000 (twice the sweep's), seed $SEED 1 (the sweep's),
# time cells with $TIME_CONFIG (default results/speed/configs/mem16.toml: a
# 2^16 memory, with which the landing tolerance came sooner in the speed
# study), energy cells with $ENERGY_CONFIG (default the sweep's,
# results/validation/energy.toml); an empty TIME_CONFIG= or ENERGY_CONFIG=
# trains with glider train's defaults. $INIT_POLICY (unset: a random network)
# starts every retried cell from that policy file (`glider train
# --init-policy`), e.g. the neighbouring body's that succeeded, or the same
# body's policy for the other objective (docs/sweep.md). Name cells
# as arguments to retry only those (e.g. 000-time-b0.025-r25-s1); with
# none, every failing cell.
#
# Resumable like the sweep: run it again with the same settings and the
# finished retries are skipped, started ones resume from their checkpoints.
#
# Usage: [SWEEP=D] [OUT=D] [STEPS=N] [SEED=S] [JOBS=J] [THREADS=T]
#        [TIME_CONFIG=F] [ENERGY_CONFIG=F] [INIT_POLICY=F]
#        scripts/sweep-retry.sh [CELL...]
set -euo pipefail
cd "$(dirname "$0")/.."
SWEEP=${SWEEP:-results/sweep}
OUT=${OUT:-results/sweep-retry}
STEPS=${STEPS:-4800000}
SEED=${SEED:-1}
JOBS=${JOBS:-2}
THREADS=${THREADS:-1}
TIME_CONFIG=${TIME_CONFIG-results/speed/configs/mem16.toml}
ENERGY_CONFIG=${ENERGY_CONFIG-results/validation/energy.toml}
init=()
[[ -n ${INIT_POLICY:-} ]] && init=(--init-policy "$INIT_POLICY")
[[ -f $SWEEP/summary.json ]] || {
  echo "error: $SWEEP/summary.json not found: run glider sweep collect --dir $SWEEP first" >&2
  exit 2
}
cargo build --release -q -p trainer --bin glider
G=$PWD/target/release/glider
# One line per cell to retry: NAME OBJECTIVE BETA RHO.
cells=$(python3 - "$SWEEP/summary.json" "$@" <<'PY'
import json, sys
cells = json.load(open(sys.argv[1]))["cells"]
want = set(sys.argv[2:])
names = {c["name"] for c in cells}
for w in want - names:
    sys.exit(f"error: no cell {w} in {sys.argv[1]}")
for c in cells:
    pick = c["name"] in want if want else (
        c["status"] == "finished" and not c["within_tolerance"])
    if pick:
        print(c["name"], c["objective"], repr(c["beta"]), repr(c["rho"]))
PY
)
[[ -n $cells ]] || { echo "sweep-retry: nothing to retry"; exit 0; }
mkdir -p "$OUT"
dirs=()
while read -r name obj beta rho; do
  d=$OUT/$name
  cfg=$TIME_CONFIG
  [[ $obj == energy ]] && cfg=$ENERGY_CONFIG
  cfg_args=()
  [[ -n $cfg ]] && cfg_args=(--config "$cfg")
  "$G" sweep plan --dir "$d" --objectives "$obj" --beta "$beta" --rho "$rho" \
    --seeds "$SEED" --steps "$STEPS" --threads "$THREADS" "${cfg_args[@]}" "${init[@]}"
  dirs+=("$d")
done <<<"$cells"
status=0
printf '%s\n' "${dirs[@]}" |
  xargs -P "$JOBS" -I{} "$G" sweep run --dir {} --jobs 1 --cores "$THREADS" || status=$?
# Collect what finished even if a retry failed; then report the failure.
for d in "${dirs[@]}"; do
  "$G" sweep collect --dir "$d"
done
exit "$status"
