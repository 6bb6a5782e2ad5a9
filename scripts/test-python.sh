#!/usr/bin/env bash
# The Python bindings' tests (python/, docs/python.md): builds the wheel
# into a virtual environment and runs pytest python/tests, including the
# bit-for-bit comparisons with `glider simulate` and `glider eval` and the
# short CI run of the example trainer. Fails loudly.
#
#   scripts/test-python.sh            # venv in target/pyenv (kept between runs)
#   PYTHON=python3.12 scripts/test-python.sh
#
# Needs python3 >= 3.9 with the venv module, and PyPI (maturin, numpy,
# gymnasium, pytest). The extension is built with cargo into target/ (beside
# the workspace's build, outside the workspace: `cargo test --workspace`
# never links libpython).
set -euo pipefail
cd "$(dirname "$0")/.."

py=${PYTHON:-python3}
if ! command -v "$py" >/dev/null; then
  echo "error: $py not found: the Python bindings' tests need Python >= 3.9 with venv (set PYTHON=...)" >&2
  exit 1
fi
start=$(date +%s)
venv=target/pyenv
if [ ! -x "$venv/bin/python" ]; then
  mkdir -p target
  "$py" -m venv "$venv"
fi
"$venv/bin/python" -m pip install -q --disable-pip-version-check maturin numpy gymnasium pytest
# The CLI the bit-for-bit tests compare against.
cargo build --release -p trainer --bin glider
# Build the wheel from ./python (maturin, no build isolation: the venv's
# maturin) and install it into the venv.
PATH="$PWD/$venv/bin:$PATH" CARGO_TARGET_DIR="$PWD/target" "$venv/bin/python" -m pip install -q --disable-pip-version-check \
  --no-build-isolation --force-reinstall --no-deps ./python
# From the repository root, so that `import glider` is the installed wheel.
GLIDER_BIN="$PWD/target/release/glider" "$venv/bin/python" -m pytest -q -p no:cacheprovider python/tests
echo "python tests: $(( $(date +%s) - start )) s"
