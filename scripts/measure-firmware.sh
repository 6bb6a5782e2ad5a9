#!/usr/bin/env bash
# Measures the Cortex-M4F firmware (firmware/qemu-cortex-m4) and writes
# firmware/qemu-cortex-m4/FIGURES.md:
#   * executed instructions of one forward pass and of one controller step
#     (state -> torque), counted exactly with QEMU's one-instruction-per-TB
#     execution log between the marker symbols marker_start / marker_end;
#   * instructions per multiply-accumulate of the dense layers;
#   * flash and RAM of the flight image (arm-none-eabi-size, peak stack).
#
# Usage: scripts/measure-firmware.sh   (both shipped sizes: the committed
#        7-64-64-64-1 time policy and the 7-128-128-128-1 test policy; writes
#        FIGURES.md with a summary table and each one's details)
#        GLIDER_POLICY=/abs/file.glpf FIGURES_MD=/abs/out.md scripts/measure-firmware.sh
#        (one policy)
# Needs: cargo, the thumbv7em-none-eabihf target, qemu-system-arm (>= 7.2),
# binutils-arm-none-eabi. Writes its logs under target/firmware-measure/.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
FW=$ROOT/firmware/qemu-cortex-m4
OUT_MD=${FIGURES_MD:-$FW/FIGURES.md}
WORK=$ROOT/target/firmware-measure
mkdir -p "$WORK"

if [ -z "${GLIDER_POLICY:-}" ]; then
  # Both sizes, one after the other, then one file.
  GLIDER_POLICY=$ROOT/policies/time-b0.1-r200.policy FIGURES_MD=$WORK/figures-64.md "$0"
  GLIDER_POLICY=$FW/policies/test-7x128x128x128x1.glpf FIGURES_MD=$WORK/figures-128.md "$0"
  row() { # $1 = label, $2 = pattern of the row in the per-policy files
    printf '| %s | %s | %s |\n' "$1" \
      "$(grep -F "$2" "$WORK/figures-64.md" | head -1 | awk -F'|' '{gsub(/[ *]/, "", $(NF-1)); print $(NF-1)}')" \
      "$(grep -F "$2" "$WORK/figures-128.md" | head -1 | awk -F'|' '{gsub(/[ *]/, "", $(NF-1)); print $(NF-1)}')"
  }
  per_step_us() { # instructions at 168 MHz, one instruction per cycle (a bound, not a measurement)
    awk -v n="$1" 'BEGIN { printf "%.1f", n / 168 }'
  }
  CTL64=$(grep -F "one controller step" "$WORK/figures-64.md" | awk -F'|' '{gsub(/ /, "", $(NF-1)); print $(NF-1)}')
  CTL128=$(grep -F "one controller step" "$WORK/figures-128.md" | awk -F'|' '{gsub(/ /, "", $(NF-1)); print $(NF-1)}')
  {
    echo "# Firmware figures (Cortex-M4F, QEMU mps2-an386)"
    echo
    echo "Reproduce with \`scripts/measure-firmware.sh\` (writes this file). Summary of the two"
    echo "measurements below: the committed policies' size (7→64→64→64→1, \`policies/time-b0.1-r200.policy\`;"
    echo "the energy policy has the same shape) and the 7→128→128→128→1 test policy."
    echo
    echo "| | 7→64→64→64→1 (shipped) | 7→128→128→128→1 (test) |"
    echo "|---|---|---|"
    row "multiply-accumulates per forward pass" "multiply-accumulates of the dense layers"
    row "instructions, one forward pass" "one forward pass"
    row "instructions, one controller step (state → torque)" "one controller step"
    row "**instructions per MAC, dense-layer kernel**" "instructions per MAC, dense-layer kernel"
    row "instructions per MAC, whole forward pass" "instructions per MAC, whole forward pass"
    echo "| time per controller step at 168 MHz, from the instruction count (not cycles: one instruction per cycle assumed) | $(per_step_us "$CTL64") µs | $(per_step_us "$CTL128") µs |"
    row "flash of the flight image (bytes)" "flash: .text"
    row "static RAM (bytes)" "static RAM"
    row "peak stack over a flight (bytes)" "peak stack, whole flight"
    row "peak stack, measurement image (bytes)" "peak stack, measurement image"
    echo
    sed 's/^# Firmware figures.*/# 7→64→64→64→1: the committed time policy/; s/^## /### /' "$WORK/figures-64.md"
    echo
    sed 's/^# Firmware figures.*/# 7→128→128→128→1: the test policy/; s/^## /### /' "$WORK/figures-128.md"
  } >"$OUT_MD"
  cat "$OUT_MD"
  exit 0
fi

for tool in qemu-system-arm arm-none-eabi-size arm-none-eabi-nm arm-none-eabi-objdump awk; do
  command -v "$tool" >/dev/null || { echo "error: $tool not found (apt-get install -y qemu-system-arm binutils-arm-none-eabi)" >&2; exit 1; }
done
unset RUSTFLAGS CARGO_ENCODED_RUSTFLAGS CARGO_BUILD_TARGET CARGO_TARGET_DIR

build() { # $1 = name, rest = cargo args
  local name=$1; shift
  (cd "$FW" && cargo build --release --quiet --target-dir "$WORK/target" "$@")
  cp "$WORK/target/thumbv7em-none-eabihf/release/glider-firmware-qemu-m4" "$WORK/$name.elf"
}
qemu() { # $1 = elf, rest = extra qemu args
  local elf=$1; shift
  timeout 300 qemu-system-arm -machine mps2-an386 -cpu cortex-m4 -nographic \
    -monitor none -serial none -semihosting-config enable=on,target=native "$@" -kernel "$elf"
}

echo "== building (policy: ${GLIDER_POLICY:-committed test policy})"
build flight
build measure --features measure

echo "== flight on mps2-an386"
qemu "$WORK/flight.elf" >"$WORK/flight.out"
STACK=$(awk '$1=="STACK"{print $2}' "$WORK/flight.out")
STEPS=$(awk '$1=="LAND"{print $2, $3}' "$WORK/flight.out")
POLICY_LINE=$(awk '$1=="POLICY"{$1=""; print substr($0,2)}' "$WORK/flight.out")

echo "== one forward pass, single-stepped (QEMU -singlestep -d exec,nochain)"
LOG=$WORK/exec.log
# ONE_INSN: one instruction per translation block.
source scripts/qemu-measure-lib.sh
qemu "$WORK/measure.elf" "${ONE_INSN[@]}" -d exec,nochain -D "$LOG" >"$WORK/measure.out"
MACS=$(awk '$1=="MEASURE"{print $3}' "$WORK/measure.out")
[ -n "$MACS" ] || { echo "error: no MEASURE line" >&2; cat "$WORK/measure.out" >&2; exit 1; }
MEASURE_STACK=$(awk '$1=="STACK"{print $2}' "$WORK/measure.out")

# Every `Trace` line of the log is one executed translation block, and with
# -singlestep a block is one instruction: the PC is the 2nd field of the
# bracket, QEMU's symbol name the last field. Count the lines after the
# first `marker_start` body and before the next `marker_end`, per region
# (0 = Policy::forward, 1 = Controller::torque) and per symbol; and per PC
# of region 0 for the hot-loop listing.
awk -v regions="$WORK/regions.txt" -v pcs="$WORK/pcs.txt" '
  BEGIN { r = 0; inr = 0 }
  /^Trace/ {
    sym = $NF
    if (sym == "marker_start") { inr = 1; next }
    if (sym == "marker_end") { if (inr) { inr = 0; r++ } ; next }
    if (!inr) next
    total[r]++; persym[r, sym]++; syms[sym] = 1
    if (r == 0) { split($4, f, "/"); pc[r " " f[2]]++ }
  }
  END {
    for (i = 0; i < r; i++) {
      printf "REGION %d %d\n", i, total[i] > regions
      for (s in syms) if ((i, s) in persym) printf "SYM %d %d %s\n", i, persym[i, s], s > regions
    }
    for (p in pc) printf "%s %d\n", p, pc[p] > pcs
  }' "$LOG"

FWD=$(awk '$1=="REGION" && $2==0 {print $3}' "$WORK/regions.txt")
CTL=$(awk '$1=="REGION" && $2==1 {print $3}' "$WORK/regions.txt")

if [ -z "$FWD" ] || [ -z "$CTL" ] || [ "$FWD" -eq 0 ] || [ "$CTL" -eq 0 ]; then
  echo "error: the log does not hold two non-empty marker regions:" >&2
  cat "$WORK/regions.txt" >&2
  exit 1
fi
DENSE=$(awk '$1=="SYM" && $2==0 && $4 ~ /dense_layer/ {n += $3} END {print n+0}' "$WORK/regions.txt")
TANH=$(awk '$1=="SYM" && $2==1 && $4 ~ /tanhf|expm1f/ {n += $3} END {print n+0}' "$WORK/regions.txt")
per() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.3f", a / b }'; }
PER_MAC_FWD=$(per "$FWD" "$MACS")
if [ "$DENSE" -gt 0 ]; then PER_MAC_DENSE=$(per "$DENSE" "$MACS"); else PER_MAC_DENSE="n/a (dense_layer inlined; see the symbol table)"; fi

read -r TEXT DATA BSS _ < <(arm-none-eabi-size "$WORK/flight.elf" | awk 'NR==2')
FLASH=$((TEXT + DATA))
STATIC_RAM=$((DATA + BSS))
POLICY_BYTES=$(awk '$1=="POLICY"{print $4}' "$WORK/flight.out")

# Hot loop: the instructions of a region executed at least a quarter as
# often as its most frequent one, with their disassembly.
arm-none-eabi-objdump -d --no-show-raw-insn "$WORK/measure.elf" >"$WORK/measure.dis"
hot() { # $1 = region
  awk -v R="$1" 'NR==FNR { if ($1 != R) next; a = $2; sub(/^0+/, "", a); c[a] = $3 + 0; if ($3 + 0 > max) max = $3 + 0; next }
    /^ *[0-9a-f]+:\t/ {
      a = $1; sub(/:$/, "", a); sub(/^0+/, "", a)
      if ((a in c) && c[a] * 4 >= max) {
        line = $0; sub(/^ *[0-9a-f]+:\t/, "", line); gsub(/\t/, " ", line)
        printf "%8d  %6s:  %s\n", c[a], a, line
      }
    }' "$WORK/pcs.txt" "$WORK/measure.dis"
}
HOT=$(hot 0)

SYMTAB=$(awk '$1=="SYM" { printf "| %d | %d | `%s` |\n", $2, $3, $4 }' "$WORK/regions.txt" | sort -t'|' -k2,2n -k3,3nr)

QEMU_V=$(qemu-system-arm --version | head -1)
RUSTC_V=$(rustc --version)
cat >"$OUT_MD" <<MD
# Firmware figures (Cortex-M4F, QEMU mps2-an386)

Reproduce with \`scripts/measure-firmware.sh\` (writes this file). $QEMU_V; $RUSTC_V;
release profile of \`firmware/qemu-cortex-m4\` (opt-level 3, LTO, codegen-units 1).

Policy: $POLICY_LINE
Flight from rest at the origin: outcome and control intervals: $STEPS.

## Executed instructions (exact: QEMU \`-singlestep -d exec,nochain\`, between \`marker_start\` and \`marker_end\`)

| what | instructions |
|---|---|
| one forward pass \`Policy::forward\` (standardisation, dense layers, softsign) | $FWD |
| one controller step \`Controller::torque\` (features with sinf/cosf, forward pass, tanhf) | $CTL |
| of the forward pass, inside the dense-layer kernel \`policy_runtime::mlp::dense_layer\` | $DENSE |
| tanhf (its expm1f; the rest is inlined) in the controller step | $TANH |
| multiply-accumulates of the dense layers (Σ n_in·n_out) | $MACS |
| **instructions per MAC, dense-layer kernel** | **$PER_MAC_DENSE** |
| instructions per MAC, whole forward pass | $PER_MAC_FWD |

The counts are of the instructions the CPU executed (an instruction skipped by
an IT block counts too); each region also holds the one \`bl\` that calls
\`marker_end\`. The state is a fixed mid-flight one (x = 31.5, y = −18.25,
θ = 2.1, u = 1.3, v = −0.2, w = 0.15).

Per symbol (region 0 = forward pass, 1 = controller step):

| region | instructions | symbol |
|---|---|---|
$SYMTAB

Hot loop of \`Policy::forward\` (executions, address, instruction; those run
at least a quarter as often as the most frequent one):

\`\`\`text
$HOT
\`\`\`

## Memory (the flight image, \`arm-none-eabi-size\`)

| what | bytes |
|---|---|
| flash: .text + .rodata + .data (code, constants, the ${POLICY_BYTES}-byte policy file) | $FLASH |
| static RAM: .data + .bss | $STATIC_RAM |
| peak stack, whole flight (painted stack) | $STACK |
| peak stack, measurement image | $MEASURE_STACK |
| budget (memory.x, STM32F405-class) | flash 1048576, RAM 196608 |
MD
cat "$OUT_MD"
