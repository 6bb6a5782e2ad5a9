#!/usr/bin/env bash
# Fails if a tracked file names a path outside the repository: a relative path
# (`../…`) that climbs above the repository root from the file's folder, or a
# folder of the development machine (the shared golden data, facts or paper,
# `/work/…`) that a user's clone does not have.
set -euo pipefail
top=$(git rev-parse --show-toplevel)
cd "$top"
bad=0
if git grep -n -E '(^|[^A-Za-z0-9_])shared/(golden|FACTS|paper|hooks)|/work/' -- ':!Cargo.lock' ':!scripts/check-repo-paths.sh'; then
  echo "error: the lines above name a folder outside the repository" >&2
  bad=1
fi
while IFS=: read -r file path; do
  dir=$(dirname "$file")
  resolved=$(realpath -m "$dir/$path")
  case "$resolved/" in
    "$top"/*) ;;
    *) echo "error: $file names $path, outside the repository ($resolved)" >&2; bad=1 ;;
  esac
done < <(git grep -I -o -E '(\.\./)+[A-Za-z0-9_.-]*' -- ':!Cargo.lock' ':!*.csv' ':!scripts/check-repo-paths.sh' | sort -u)
exit $bad
