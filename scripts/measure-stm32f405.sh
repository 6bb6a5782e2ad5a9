#!/usr/bin/env bash
# Measures the STM32F405 controller firmware (firmware/stm32f405) under
# QEMU's netduinoplus2 and prints:
#   * flash and RAM of the controller image (arm-none-eabi-size), the
#     embedded policy's bytes and the flash without them;
#   * executed instructions per control step (state -> torque), counted
#     exactly with QEMU's one-instruction-per-TB execution log between the
#     marker symbols marker_start / marker_end, over a whole flight of the
#     committed time policy flown across the link by `glider hil fly`;
#   * the peak stack the firmware reports in its STATUS frame after the
#     flight and an upload;
#   * the host's round-trip time per step (without single-stepping).
# Usage: scripts/measure-stm32f405.sh
# Needs: cargo, the thumbv7em-none-eabihf target, qemu-system-arm,
# binutils-arm-none-eabi. Works under target/stm32f405-measure/.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
WORK=$ROOT/target/stm32f405-measure
mkdir -p "$WORK"
for tool in qemu-system-arm arm-none-eabi-size awk; do
  command -v "$tool" >/dev/null || { echo "error: $tool not found (apt-get install -y qemu-system-arm binutils-arm-none-eabi)" >&2; exit 1; }
done
unset RUSTFLAGS CARGO_ENCODED_RUSTFLAGS CARGO_BUILD_TARGET CARGO_TARGET_DIR GLIDER_POLICY
(cd firmware/stm32f405 && cargo build --release --quiet --target-dir "$WORK/target")
ELF=$WORK/target/thumbv7em-none-eabihf/release/glider-firmware-stm32f405
cargo build --release --quiet -p trainer --bin glider
GLIDER=$ROOT/target/release/glider
POLICY=$ROOT/policies/time-b0.1-r200.policy

read -r TEXT DATA BSS _ < <(arm-none-eabi-size "$ELF" | awk 'NR==2')
PBYTES=$(stat -c %s "$POLICY")
echo "flash (text+data): $((TEXT + DATA)) bytes, of which the embedded policy $PBYTES: $((TEXT + DATA - PBYTES)) bytes without it"
echo "static RAM (data+bss): $((DATA + BSS)) bytes (two policy buffers of 40960 bytes each: $((DATA + BSS - 81920)) bytes besides them)"

free_port() { python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])' 2>/dev/null || echo 47470; }

# ONE_INSN: one instruction per translation block.
source scripts/qemu-measure-lib.sh
PORT=$(free_port)
FIFO=$WORK/exec.fifo
rm -f "$FIFO"; mkfifo "$FIFO"
# Count the instructions between each marker_start and marker_end.
awk '
  /^Trace/ {
    sym = $NF
    if (sym == "marker_start") { inr = 1; n = 0; next }
    if (sym == "marker_end") { if (inr) { inr = 0; k++; s += n; if (n > mx) mx = n; if (mn == 0 || n < mn) mn = n } ; next }
    if (inr) n++
  }
  END { if (k) printf "instructions per control step (state -> torque), %d steps: mean %.0f, min %d, max %d\n", k, s / k, mn, mx }
' "$FIFO" >"$WORK/steps.txt" &
AWK=$!
timeout 600 qemu-system-arm -machine netduinoplus2 -nographic -monitor none \
  -serial "tcp:127.0.0.1:$PORT,server=on,wait=off,nodelay=on" "${ONE_INSN[@]}" \
  -d exec,nochain -D "$FIFO" -kernel "$ELF" &
QEMU=$!
trap 'kill $QEMU 2>/dev/null || true' EXIT
"$GLIDER" hil fly --port "tcp:127.0.0.1:$PORT" --policy "$POLICY" --timeout-ms 60000 >"$WORK/fly-singlestep.txt"
kill "$QEMU"; wait "$QEMU" 2>/dev/null || true
wait "$AWK" || true
cat "$WORK/steps.txt"

PORT=$(free_port)
timeout 600 qemu-system-arm -machine netduinoplus2 -nographic -monitor none \
  -serial "tcp:127.0.0.1:$PORT,server=on,wait=off,nodelay=on" -kernel "$ELF" &
QEMU=$!
trap 'kill $QEMU 2>/dev/null || true' EXIT
"$GLIDER" hil fly --port "tcp:127.0.0.1:$PORT" --policy "$POLICY" --timeout-ms 10000
"$GLIDER" hil upload --port "tcp:127.0.0.1:$PORT" --policy "$ROOT/policies/energy-b0.1-r200.policy" --timeout-ms 10000
"$GLIDER" hil fly --port "tcp:127.0.0.1:$PORT" --policy "$ROOT/policies/energy-b0.1-r200.policy" --timeout-ms 10000
"$GLIDER" hil status --port "tcp:127.0.0.1:$PORT"
kill "$QEMU"; wait "$QEMU" 2>/dev/null || true
echo "(DWT cycles read 0 under QEMU: not a measurement)"
