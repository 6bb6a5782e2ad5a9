#!/usr/bin/env bash
# Optimal-control labels for the states a policy visits (DAgger with
# `glider oc` as the expert), for `glider imitate`: the policy flies from
# COUNT starts (x0, theta0 at rest, scripts/r2-starts.sh offset by 500 from
# scripts/oc-demos.sh's), and from the first state of each flight past each
# x in CUTS `glider oc` solves the rest of the flight, warm-started from the
# policy's own flight from that state. Resumable: a solved DIR/kNN-xC is
# skipped, a failed one retried. Needs a `--features oc` build of glider.
#
#   scripts/oc-dagger.sh GLIDER POLICY OBJECTIVE COUNT DIR [JOBS] [CUTS]
#
# e.g. scripts/oc-dagger.sh target/release/glider bc.policy energy 12 demos/dagger 2 "20 50 80"
set -euo pipefail
if [ $# -lt 5 ]; then
    sed -n 2,12p "$0" >&2
    exit 2
fi
glider=$1 policy=$2 objective=$3 count=$4 dir=$5 jobs=${6:-1} cuts=${7:-"20 50 80"}
[ -x "$glider" ] || { echo "oc-dagger: $glider is not an executable" >&2; exit 2; }
[ -f "$policy" ] || { echo "oc-dagger: no policy $policy" >&2; exit 2; }
mkdir -p "$dir/flights"
"$(dirname "$0")/r2-starts.sh" "$count" 500 | while read -r k x0 th0; do
    flight=$dir/flights/k$k.csv
    [ -e "$flight" ] || "$glider" eval --policy "$policy" --x0 "$x0" --theta0 "$th0" --out "$flight" > /dev/null 2>&1
    for c in $cuts; do
        out=$dir/k$k-x$c
        if [ -e "$out/summary.json" ]; then continue; fi
        # The first state past x = c, theta wrapped into (-pi, pi].
        state=$(awk -F, -v c="$c" 'NR > 1 && $2 >= c {
            pi = atan2(0, -1); r = $4 - 2 * pi * int($4 / (2 * pi))
            if (r > pi) r -= 2 * pi; if (r <= -pi) r += 2 * pi
            printf "--x0 %s --y0 %s --theta0 %.17g --u0 %s --v0 %s --w0 %s", $2, $3, r, $5, $6, $7; exit }' "$flight")
        [ -n "$state" ] || continue
        rm -rf "$out"
        echo "$glider oc --objective $objective $state --guess $policy --out $out > $out.log 2>&1"
    done
done | xargs -P "$jobs" -I{} bash -c '{} || echo "oc-dagger: failed: {}" >&2'
echo "oc-dagger: $(ls "$dir"/k*/summary.json 2>/dev/null | wc -l) solved in $dir"
