#!/usr/bin/env bash
# libm against micromath on the Cortex-M4F (QEMU mps2-an386), for the state
# estimator's elementary functions: executed instructions of 64 calls of
# libm's sincosf, micromath's sin + cos, libm's sqrtf and micromath's sqrt,
# counted exactly from QEMU's one-instruction-per-TB execution log between
# the firmware's marker symbols (feature `elementary`), and micromath's
# largest error against libm. Prints a Markdown table.
#
# Usage: scripts/measure-elementary.sh
# Needs: cargo, the thumbv7em-none-eabihf target, qemu-system-arm.
# Logs under target/elementary-measure/.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
FW=$ROOT/firmware/qemu-cortex-m4
WORK=$ROOT/target/elementary-measure
POLICY=$ROOT/policies/time-b0.1-r200.policy
mkdir -p "$WORK"
unset RUSTFLAGS CARGO_ENCODED_RUSTFLAGS CARGO_BUILD_TARGET CARGO_TARGET_DIR
(cd "$FW" && GLIDER_POLICY=$POLICY cargo build --release --quiet --target-dir "$WORK/target" --features elementary)
cp "$WORK/target/thumbv7em-none-eabihf/release/glider-firmware-qemu-m4" "$WORK/elementary.elf"
source scripts/qemu-measure-lib.sh
timeout 600 qemu-system-arm -machine mps2-an386 -cpu cortex-m4 -nographic -monitor none \
  -serial none -semihosting-config enable=on,target=native "${ONE_INSN[@]}" \
  -d exec,nochain -D "$WORK/exec.log" -kernel "$WORK/elementary.elf" >"$WORK/measure.out"
grep -q '^MEASURE-ELEM ' "$WORK/measure.out" || { cat "$WORK/measure.out" >&2; exit 1; }
# Regions: forward, controller, then the four of `elementary`.
count_regions "$WORK/exec.log" >"$WORK/regions.txt"
read -r _ _ LSC MSC LSQ MSQ <"$WORK/regions.txt"
ERR=$(sed -n 's/.*maxerr \(.*\)$/\1/p' "$WORK/measure.out")
echo "| Cortex-M4F, instructions per call (64 calls) | libm | micromath |"
echo "|---|---|---|"
echo "| sin and cos of one angle | $((LSC / 64)) (sincosf) | $((MSC / 64)) (sin + cos) |"
echo "| sqrt | $((LSQ / 64)) (sqrtf) | $((MSQ / 64)) |"
echo
echo "micromath's largest error against libm: $ERR"
