#!/usr/bin/env bash
# The starts of scripts/oc-demos.sh and scripts/oc-dagger.sh: COUNT lines
# "k x0 theta0" (k from 01), the k-th point of the R2 low-discrepancy
# sequence (the plastic number's constants) from index k + OFFSET mapped onto
# the training distribution's x0 in [-10, 10] and theta0 in [-pi, pi).
#
#   scripts/r2-starts.sh COUNT [OFFSET]
set -euo pipefail
[ $# -ge 1 ] || { sed -n 2,7p "$0" >&2; exit 2; }
awk -v n="$1" -v off="${2:-0}" 'BEGIN {
    g = 1.32471795724474602596; a1 = 1 / g; a2 = 1 / (g * g); pi = atan2(0, -1)
    for (k = 1; k <= n; k++) {
        u1 = (0.5 + a1 * (k + off)) % 1; u2 = (0.5 + a2 * (k + off)) % 1
        printf "%02d %.6f %.6f\n", k, -10 + 20 * u1, -pi + 2 * pi * u2
    }
}'
