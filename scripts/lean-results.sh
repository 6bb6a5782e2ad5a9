#!/usr/bin/env bash
# Keeps results/ lean (issue 44): every tracked CSV under results/ of at least
# MIN_BYTES (default 65536) is replaced by its gzip copy NAME.csv.gz (`gzip -9
# -n`: the same bytes on every machine), which `glider study`, `glider plot`
# and the other readers take in place of NAME.csv; Markdown links to it under
# results/ and docs/ are pointed at the .gz. Idempotent: run it after adding
# a study's results, before committing them.
#
# OUT_OF_TREE="results/speed results/algorithms": the raw training logs
# (episodes.csv, evals.csv) of those studies' run directories are removed
# from the tree instead (they are 100+ MB even compressed); each study's
# LOGS.md lists, per removed log, its rows, bytes and SHA-256 and the command
# that regenerates it (`glider train … --steps N`: training is deterministic
# by episode, so a log is regenerated bit for bit except evals.csv's wall_s
# column, which is wall-clock).
#
# Usage: [MIN_BYTES=65536] [OUT_OF_TREE="DIR ..."] [DRY_RUN=1] scripts/lean-results.sh
set -euo pipefail
cd "$(dirname "$0")/.."
MIN_BYTES=${MIN_BYTES:-65536}
OUT_OF_TREE=${OUT_OF_TREE-}
run() { if [[ -n "${DRY_RUN:-}" ]]; then echo "would: $*"; else "$@"; fi; }

for study in $OUT_OF_TREE; do
  [[ -d "$study" ]] || { echo "error: no study directory $study" >&2; exit 2; }
  logs=$(git ls-files "$study" | grep -E '/runs/[^/]+/(episodes|evals)\.csv$' || true)
  [[ -n "$logs" ]] || continue
  out=$study/LOGS.md
  if [[ ! -f "$out" ]]; then
    {
      echo "# Raw training logs of $study (kept out of the tree)"
      echo
      echo "The run directories under this study keep their config, run.json, policy and"
      echo "report; their raw logs (\`episodes.csv\`, \`evals.csv\`) are not committed (the"
      echo "repository keeps results under 40 MB; see scripts/lean-results.sh). Each row"
      echo "gives what the log held when it was removed and the command that trains the"
      echo "run again from its own config to the same number of environment steps;"
      echo "training is deterministic by episode for the same trainer, so the regenerated"
      echo "\`episodes.csv\` has the SHA-256 below (a run continued across trainer commits"
      echo "says so in the study's README), and \`evals.csv\` differs only in its"
      echo "wall-clock column \`wall_s\`."
      echo
      echo "| run | log | rows | bytes | SHA-256 | regenerate with |"
      echo "|---|---|---|---|---|---|"
    } > "$out.tmp"
  else
    cp "$out" "$out.tmp"
  fi
  for f in $logs; do
    dir=$(dirname "$f")
    rows=$(( $(wc -l < "$f") - 1 ))
    bytes=$(wc -c < "$f")
    sha=$(sha256sum "$f" | cut -d' ' -f1)
    if [[ -f "$dir/episodes.csv" ]]; then
      steps=$(tail -n 1 "$dir/episodes.csv" | cut -d, -f2)
    else
      steps=$(tail -n 1 "$dir/evals.csv" | cut -d, -f2)
    fi
    every=$(sed -n 's/.*"eval_every": *\([0-9]*\).*/\1/p' "$dir/run.json" | head -n 1)
    seed=$(sed -n 's/^seed *= *\([0-9]*\).*/\1/p' "$dir/config.toml" | head -n 1)
    best=""
    grep -q '"keep_best": *true' "$dir/run.json" && best=" --keep-best"
    cmd="glider train --config $dir/config.toml --seed ${seed:-?} --steps $steps$best --eval-every ${every:-10} --run-dir runs/regen/${dir#results/}"
    echo "| \`${dir#"$study"/}\` | $(basename "$f") | $rows | $bytes | \`$sha\` | \`$cmd\` |" >> "$out.tmp"
  done
  if [[ -n "${DRY_RUN:-}" ]]; then
    echo "would write $out ($(wc -l < "$out.tmp") lines) and remove $(echo "$logs" | wc -l) logs"
    rm "$out.tmp"
  else
    mv "$out.tmp" "$out"
    echo "$logs" | xargs git rm -q
    git add "$out"
  fi
done

git ls-files -z 'results/*.csv' | while IFS= read -r -d '' f; do
  [[ -f "$f" ]] || continue
  (( $(wc -c < "$f") >= MIN_BYTES )) || continue
  run gzip -9 -n -f "$f"
  run git rm -q --cached "$f"
  run git add "$f.gz"
  # Links in Markdown: (…/NAME.csv) → (…/NAME.csv.gz).
  base=$(basename "$f")
  for md in $(git grep -l -F "$base)" -- 'results/*.md' 'docs/*.md' README.md || true); do
    [[ -n "${DRY_RUN:-}" ]] && continue
    python3 - "$md" "$f" <<'PY'
import os, re, sys
md, target = sys.argv[1], os.path.normpath(sys.argv[2])
text = open(md).read()
def fix(m):
    link = m.group(1)
    if os.path.normpath(os.path.join(os.path.dirname(md), link)) == target:
        return "](" + link + ".gz)"
    return m.group(0)
new = re.sub(r"\]\(([^)\s]+\.csv)\)", fix, text)
if new != text:
    open(md, "w").write(new)
PY
  done
done
echo "tracked results/: $(git ls-files -z results | xargs -0 cat | wc -c) bytes"
