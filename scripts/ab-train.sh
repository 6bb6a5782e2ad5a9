#!/usr/bin/env bash
# A/B wall-clock of two `glider` binaries on the same fixed training run,
# alternating A, B, A, B, … (ROUNDS pairs, default 3), and a check that both
# wrote the same policy file and episode log bit for bit (a speed change
# that must not change the result). Needs the whole machine.
#
# Usage: [ROUNDS=3] [STEPS=120000] [CONFIG=results/speed/configs/mem16.toml]
#        scripts/ab-train.sh GLIDER_A GLIDER_B [extra `glider train` flags]
# e.g. build the older commit, copy target/release/glider to /tmp/glider-a,
# build this one, then: scripts/ab-train.sh /tmp/glider-a target/release/glider
set -euo pipefail
A=${1:?usage: scripts/ab-train.sh GLIDER_A GLIDER_B [flags]}
B=${2:?usage: scripts/ab-train.sh GLIDER_A GLIDER_B [flags]}
shift 2
ROUNDS=${ROUNDS:-3}
STEPS=${STEPS:-120000}
CONFIG=${CONFIG:-results/speed/configs/mem16.toml}
for g in "$A" "$B"; do [[ -x "$g" ]] || { echo "error: $g is not an executable" >&2; exit 2; }; done
[[ -f "$CONFIG" ]] || { echo "error: no config file $CONFIG" >&2; exit 2; }
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
one() { # label binary [flags] → wall seconds
  local label=$1 bin=$2 d=$TMP/$1 s e
  shift 2
  rm -rf "$d"
  s=$(date +%s%N)
  "$bin" train --config "$CONFIG" --objective time --seed 1 --steps "$STEPS" \
    --out "$d/p.policy" --run-dir "$d" "$@" > "$TMP/$label.log" 2>&1 \
    || { echo "error: $bin failed:" >&2; tail -n 5 "$TMP/$label.log" >&2; exit 1; }
  e=$(date +%s%N)
  awk -v n=$((e - s)) 'BEGIN { printf "%.2f", n / 1e9 }'
}
EXTRA=("$@")
sa=0; sb=0
for i in $(seq "$ROUNDS"); do
  ta=$(one a "$A" "${EXTRA[@]}"); tb=$(one b "$B" "${EXTRA[@]}")
  cmp -s "$TMP/a/p.policy" "$TMP/b/p.policy" && cmp -s "$TMP/a/episodes.csv" "$TMP/b/episodes.csv" \
    || { echo "error: round $i: the two binaries trained different bits" >&2; exit 1; }
  awk -v i="$i" -v a="$ta" -v b="$tb" \
    'BEGIN { printf "round %d: A %.1f s, B %.1f s (B/A %.3f), same bits\n", i, a, b, b / a }'
  sa=$(awk -v x="$sa" -v y="$ta" 'BEGIN { print x + y }'); sb=$(awk -v x="$sb" -v y="$tb" 'BEGIN { print x + y }')
done
awk -v a="$sa" -v b="$sb" -v cpu="$(lscpu | sed -n 's/^Model name: *//p')" \
  'BEGIN { printf "total: A %.1f s, B %.1f s: B takes %.1f %% less wall-clock (%s)\n", a, b, 100 * (1 - b / a), cpu }'
