#!/usr/bin/env bash
# Re-creates results/oc/: the optimal landings of (β, ρ*) = (0.1, 200) next to
# the committed policies (time; energy with T free, T ≤ 131, T ≤ 137), each
# with its command, stdout and wall seconds, then the open-loop OC schedules
# against the policies under Ψ noise (robustness.txt/.csv).
# Needs IPOPT (apt-get install coinor-libipopt-dev). `scripts/oc-results.sh
# bounded` re-runs only the two T-bounded energy solves.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -p trainer --features oc
g=target/release/glider
run() {
  local dir=$1; shift
  mkdir -p "$dir"
  echo "glider $*" > "$dir/command.txt"
  local t0 t1
  t0=$(date +%s.%N)
  "$g" --force "$@" 2> "$dir/progress.txt" | tee "$dir/stdout.txt"
  t1=$(date +%s.%N)
  echo "wall $(echo "$t1 - $t0" | bc) s" >> "$dir/stdout.txt"
}
# The time optimum from the flight of the uwb-trained time policy (the best
# of the guesses tried: 114.847; the flights of results/oc/policies/'s time
# policy and of the sweep's cell 015 give 114.992 and 115.419 at the same
# N = 9, results/oc/README.md).
[ "${1:-}" = bounded ] || run results/oc/time oc --objective time --turns 9 --guess results/estimation/trained-uwb/time-uwb.policy --compare results/oc/policies/time-b0.1-r200.policy --out results/oc/time
[ "${1:-}" = bounded ] || run results/oc/energy oc --objective energy --compare results/oc/policies/energy-b0.1-r200.policy --out results/oc/energy
# The bounded runs fix N = 11 (N = 10 is worse at T ≤ 131, and the T-free
# optimum's 13 turns do not fit: see results/oc/README.md).
run results/oc/energy-tmax131 oc --objective energy --t-max 131 --turns 11 --compare results/oc/policies/energy-b0.1-r200.policy --out results/oc/energy-tmax131
run results/oc/energy-tmax137 oc --objective energy --t-max 137 --turns 11 --compare results/oc/policies/energy-b0.1-r200.policy --out results/oc/energy-tmax137
# The optima at the policies' own T (issue 41): the committed energy policy's
# 134.32 and the gamma = 1 attempt's 146.11 (results/optimum).
run results/oc/energy-tmax134 oc --objective energy --t-max 134.32 --turns 11 --compare policies/energy-b0.1-r200.policy --out results/oc/energy-tmax134
run results/oc/energy-tmax146 oc --objective energy --t-max 146.11 --guess results/oc/energy/trajectory.csv.gz --compare results/optimum/attempts/energy-g1-precision/energy-g1.policy --out results/oc/energy-tmax146
rm -f results/oc/energy-tmax134/{trajectory.csv,compare.svg} results/oc/energy-tmax146/{trajectory.csv,compare.svg}
robust() {
  echo "glider oc --robustness --compare $2 --out $1" > "$1/robustness-command.txt"
  "$g" --force oc --robustness --compare "$2" --out "$1" > "$1/robustness.txt"
}
[ "${1:-}" = bounded ] || robust results/oc/time results/oc/policies/time-b0.1-r200.policy
[ "${1:-}" = bounded ] || robust results/oc/energy results/oc/policies/energy-b0.1-r200.policy
