#!/usr/bin/env bash
# Measures the C integration (firmware/c-example) on a Cortex-M4F (QEMU
# mps2-an386) with the committed time policy and writes
# firmware/c-example/FIGURES.md:
#   * flash and static RAM of the controller path alone: size_probe.c built
#     without and with a glider_policy_validate + glider_controller_torque
#     call (arm-none-eabi-size; the difference, blob included and excluded);
#   * peak stack of glider_policy_validate and glider_controller_torque
#     (painted stack, printed by the example), and of the whole flight.
# Needs: cargo, the thumbv7em-none-eabihf target, qemu-system-arm,
# gcc-arm-none-eabi, libnewlib-arm-none-eabi.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
EX=$ROOT/firmware/c-example
OUT_MD=${FIGURES_MD:-$EX/FIGURES.md}
POLICY=${GLIDER_POLICY:-$ROOT/policies/time-b0.1-r200.policy}
WORK=$ROOT/target/c-example/measure
mkdir -p "$WORK"
unset RUSTFLAGS CARGO_ENCODED_RUSTFLAGS CARGO_BUILD_TARGET CARGO_TARGET_DIR

cargo build --quiet --release -p trainer --bin glider
cargo build --quiet -p policy-runtime-capi --profile capi --target thumbv7em-none-eabihf \
  --target-dir "$ROOT/target/c-example/cargo"
LIB=$ROOT/target/c-example/cargo/thumbv7em-none-eabihf/capi/libpolicy_runtime_capi.a
"$ROOT/target/release/glider" export --policy "$POLICY" --format c --out "$WORK/blob.h" >/dev/null
ID=$(basename "$POLICY" | sed 's/\.[^.]*$//; s/[^A-Za-z0-9]/_/g' | tr 'A-Z' 'a-z')
BLOB_BYTES=$(stat -c %s "$POLICY")

CFLAGS=(-std=c11 -O2 -Wall -Wextra -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16
  -ffunction-sections -fdata-sections -I "$ROOT/policy-runtime-capi/include"
  "-DGLIDER_BLOB_HEADER=\"$WORK/blob.h\"" "-DGLIDER_BLOB=$ID" -T "$EX/mps2-an386.ld"
  -Wl,--gc-sections -Wl,--no-warn-execstack)
arm-none-eabi-gcc "${CFLAGS[@]}" -nostartfiles --specs=nano.specs --specs=rdimon.specs \
  "$EX/main_mps2.c" "$EX/flight.c" "$LIB" -lm -o "$WORK/flight.elf"
arm-none-eabi-gcc "${CFLAGS[@]}" -nostdlib "$EX/size_probe.c" "$LIB" -lgcc -o "$WORK/probe-empty.elf"
arm-none-eabi-gcc "${CFLAGS[@]}" -nostdlib -DPROBE_CONTROLLER "$EX/size_probe.c" "$LIB" -lgcc \
  -o "$WORK/probe-controller.elf"

timeout 300 qemu-system-arm -machine mps2-an386 -cpu cortex-m4 -nographic -monitor none \
  -serial none -semihosting-config enable=on,target=native -kernel "$WORK/flight.elf" >"$WORK/flight.out"
timeout 60 qemu-system-arm -machine mps2-an386 -cpu cortex-m4 -nographic -monitor none \
  -serial none -semihosting-config enable=on,target=native -kernel "$WORK/probe-controller.elf" \
  || { echo "error: the size probe failed (exit $?)" >&2; exit 1; }
read -r _ SV _ ST _ SF < <(awk '$1=="STACK_CALLS"{print $2, $3, $4, $5, $6, $7}' "$WORK/flight.out")
STACK=$(awk '$1=="STACK"{print $2}' "$WORK/flight.out")
POLICY_LINE=$(awk '$1=="POLICY"{$1=""; print substr($0,2)}' "$WORK/flight.out")
LAND=$(awk '$1=="LAND"{print $2, $3}' "$WORK/flight.out")

size_of() { arm-none-eabi-size "$1" | awk 'NR==2 {print $1, $2, $3}'; }
read -r ET ED EB < <(size_of "$WORK/probe-empty.elf")
read -r CT CD CB < <(size_of "$WORK/probe-controller.elf")
read -r FT FD FB < <(size_of "$WORK/flight.elf")
FLASH=$(( (CT + CD) - (ET + ED) ))
CODE=$(( FLASH - BLOB_BYTES ))
RAM=$(( (CD + CB) - (ED + EB) ))

cat >"$OUT_MD" <<MD
# C integration figures (Cortex-M4F, QEMU mps2-an386)

Reproduce with \`scripts/measure-c-example.sh\` (writes this file).
$(arm-none-eabi-gcc --version | head -1); $(rustc --version); $(qemu-system-arm --version | head -1).
Static library: \`cargo build -p policy-runtime-capi --profile capi --target thumbv7em-none-eabihf\`
(release, \`panic = "abort"\`); C compiled with \`-O2 -mcpu=cortex-m4 -mfloat-abi=hard -mfpu=fpv4-sp-d16\`,
linked with \`--gc-sections\`.

Policy: $POLICY_LINE ($(basename "$POLICY")); the C example's flight: $LAND.

| what | bytes |
|---|---|
| flash of the controller path (validate + controller step, blob included) | $FLASH |
| of which the policy blob | $BLOB_BYTES |
| of which code and constants (decoder, CRC, forward pass, sinf/cosf/tanhf, soft-float helpers) | $CODE |
| static RAM: \`GliderPolicy\` (384) + \`float scratch[136]\` (544) + the probe's own volatile state and result (28) and padding | $RAM |
| peak stack of \`glider_policy_validate\` | $SV |
| peak stack of \`glider_controller_torque\` (mid-flight state) | $ST |
| peak stack of \`glider_controller_torque\` (θ = 10⁶: sinf/cosf's large-argument path) | $SF |
| peak stack of the whole example flight (with newlib printf and the plant) | $STACK |
| the whole example image (text, data, bss) | $FT, $FD, $FB |

Flash and RAM are the difference of \`arm-none-eabi-size\` between
\`size_probe.c\` built with and without the two calls; stacks are painted
words below the caller's stack pointer that the call overwrote.
MD
cat "$OUT_MD"
