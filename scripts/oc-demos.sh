#!/usr/bin/env bash
# Optimal-control demonstrations for `glider imitate`: `glider oc` solutions
# from COUNT starts of the training distribution's (x0, theta0) (the body at
# rest: u = v = 0), spread evenly (scripts/r2-starts.sh), each warm-started
# from the origin's optimum. Resumable: a start whose DIR/kNN/summary.json
# exists is skipped. Needs a `--features oc` build of glider.
#
#   scripts/oc-demos.sh GLIDER OBJECTIVE COUNT DIR [JOBS] [GUESS]
#
# e.g. scripts/oc-demos.sh target/release/glider energy 16 demos/energy 2 results/oc/energy/trajectory.csv.gz
set -euo pipefail
if [ $# -lt 4 ]; then
    sed -n 2,10p "$0" >&2
    exit 2
fi
glider=$1 objective=$2 count=$3 dir=$4 jobs=${5:-1}
guess=${6:-results/oc/$objective/trajectory.csv.gz}
[ -x "$glider" ] || { echo "oc-demos: $glider is not an executable" >&2; exit 2; }
[ -e "$guess" ] || { echo "oc-demos: no guess $guess" >&2; exit 2; }
mkdir -p "$dir"
"$(dirname "$0")/r2-starts.sh" "$count" | while read -r k x0 th0; do
    out=$dir/k$k
    if [ -e "$out/summary.json" ]; then continue; fi
    rm -rf "$out"
    echo "$glider oc --objective $objective --x0 $x0 --theta0 $th0 --guess $guess --out $out > $out.log 2>&1"
done | xargs -P "$jobs" -I{} bash -c '{} || echo "oc-demos: failed: {}" >&2'
echo "oc-demos: $(ls "$dir"/k*/summary.json 2>/dev/null | wc -l) of $count solved in $dir"
