#!/usr/bin/env bash
# Measures the state estimator on the Cortex-M4F firmware (QEMU mps2-an386)
# next to the controller: executed instructions of one controller step, one
# estimator prediction (one Δt, 10 RK4 substeps, the finite-difference
# Jacobian) and one update (gyro, accelerometer, position fix), counted
# exactly from QEMU's one-instruction-per-TB execution log between the
# marker symbols; flash, static RAM and peak stack of the flight images
# with and without the estimator. Prints a Markdown table.
#
# Usage: scripts/measure-estimator.sh [POLICY]   (default: the committed time policy)
# Needs: cargo, the thumbv7em-none-eabihf target, qemu-system-arm,
# binutils-arm-none-eabi. Logs under target/estimator-measure/.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
FW=$ROOT/firmware/qemu-cortex-m4
WORK=$ROOT/target/estimator-measure
POLICY=$(realpath "${1:-$ROOT/policies/time-b0.1-r200.policy}")
mkdir -p "$WORK"
unset RUSTFLAGS CARGO_ENCODED_RUSTFLAGS CARGO_BUILD_TARGET CARGO_TARGET_DIR
build() { # $1 = name, rest = cargo args
  local name=$1; shift
  (cd "$FW" && GLIDER_POLICY=$POLICY cargo build --release --quiet --target-dir "$WORK/target" "$@")
  cp "$WORK/target/thumbv7em-none-eabihf/release/glider-firmware-qemu-m4" "$WORK/$name.elf"
}
qemu() { # $1 = elf, rest = extra qemu args
  local elf=$1; shift
  timeout 600 qemu-system-arm -machine mps2-an386 -cpu cortex-m4 -nographic \
    -monitor none -serial none -semihosting-config enable=on,target=native "$@" -kernel "$elf"
}
source scripts/qemu-measure-lib.sh
build flight
build flight-sensors --features sensors
build measure-sensors --features measure,sensors
qemu "$WORK/flight.elf" >"$WORK/flight.out"
qemu "$WORK/flight-sensors.elf" >"$WORK/flight-sensors.out"
qemu "$WORK/measure-sensors.elf" "${ONE_INSN[@]}" -d exec,nochain -D "$WORK/exec.log" >"$WORK/measure.out"
grep -q '^MEASURE-EST .* ok true true' "$WORK/measure.out" || { cat "$WORK/measure.out" >&2; exit 1; }
# Region order in the measure image: forward, controller, predict, update.
count_regions "$WORK/exec.log" >"$WORK/regions.txt"
read -r FORWARD CONTROLLER PREDICT UPDATE <"$WORK/regions.txt"
size() { arm-none-eabi-size -A "$1" | awk '$1==".text"||$1==".rodata"||$1==".vector_table"{f+=$2} $1==".data"{f+=$2; r+=$2} $1==".bss"{r+=$2} END{printf "%d %d\n", f, r}'; }
read -r FLASH0 RAM0 < <(size "$WORK/flight.elf")
read -r FLASH1 RAM1 < <(size "$WORK/flight-sensors.elf")
STACK0=$(awk '$1=="STACK"{print $2}' "$WORK/flight.out")
STACK1=$(awk '$1=="STACK"{print $2}' "$WORK/flight-sensors.out")
STEPS=$(awk '$1=="LAND"{print $3}' "$WORK/flight-sensors.out")
echo "| Cortex-M4F, $(basename "$POLICY") | controller | estimator |"
echo "|---|---|---|"
echo "| instructions per control step | $CONTROLLER (forward pass $FORWARD) | $((PREDICT + UPDATE)) (predict $PREDICT, update with a fix $UPDATE) |"
echo "| flash of the flight image (bytes) | $FLASH0 | $FLASH1 (+$((FLASH1 - FLASH0)), with the sensor model) |"
echo "| static RAM (bytes) | $RAM0 | $RAM1 |"
echo "| peak stack over a flight (bytes) | $STACK0 | $STACK1 |"
echo
echo "flight from sensors: $STEPS control steps"
