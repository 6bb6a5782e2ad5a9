#!/bin/sh
# Solves again, from the landing policies of results/sweep-retry, the sweep's
# time problems whose own cell policy does not land (000, 023, 028): the
# retries' flights are better guesses than the cells' own. `glider oc` keeps
# the better of the solution already in the problem's directory and the new
# one, so running this never makes a result worse; the cell's own policy
# stays the one compared (and so the one summary.json's ratio is of).
#
#   scripts/sweep-oc-retry-guesses.sh [SWEEP_DIR]    (default results/sweep)
#
# Needs a glider built with `--features oc` (GLIDER=path, default
# target/release/glider) and the sweep's problems solved once by
# `glider sweep oc` (this only adds guesses). Each solve appends to the
# problem's log, DIR/oc/NAME.log.
set -eu
root=$(cd "$(dirname "$0")/.." && pwd)
dir=${1:-$root/results/sweep}
glider=${GLIDER:-$root/target/release/glider}
retry=$root/results/sweep-retry
"$glider" oc --help >/dev/null 2>&1 || {
  echo "error: $glider has no 'oc' command (build it with --features oc)" >&2
  exit 2
}

# NAME CELL BETA RHO GUESS_POLICY
while read -r name cell beta rho guess; do
  own="cells/$cell/$cell.policy"
  if [ ! -f "$dir/$own" ] || [ ! -f "$retry/$guess" ]; then
    echo "skip $name: $dir/$own or $retry/$guess missing" >&2
    continue
  fi
  echo "== $name from $guess"
  (cd "$dir" && "$glider" --force oc --objective time --beta "$beta" --rho "$rho" \
    --turns auto --guess "$retry/$guess" --compare "$own" --out "oc/$name") \
    >>"$dir/oc/$name.log" 2>&1 || echo "   (no better valid solution: see oc/$name.log)"
done <<'EOF'
time-b0.025-r25 000-time-b0.025-r25-s1 0.025 25 from-energy/000-time-b0.025-r25-s1/cells/000-time-b0.025-r25-s1/000-time-b0.025-r25-s1.policy
time-b0.2-r800 023-time-b0.2-r800-s1 0.2 800 chain/023-time-b0.2-r800-s1/cells/000-time-b0.2-r800-s1/000-time-b0.2-r800-s1.policy
time-b0.4-r400 028-time-b0.4-r400-s1 0.4 400 chain/028-time-b0.4-r400-s1/cells/000-time-b0.4-r400-s1/000-time-b0.4-r400-s1.policy
EOF
