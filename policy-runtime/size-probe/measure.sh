#!/usr/bin/env bash
# Flash and static RAM of a 7→64→64→1 policy in a Cortex-M4F image.
# Needs the thumbv7em-none-eabihf target and arm-none-eabi-size
# (Debian: binutils-arm-none-eabi).
set -euo pipefail
cd "$(dirname "$0")"
cargo build --release --target thumbv7em-none-eabihf --bins
dir=target/thumbv7em-none-eabihf/release
size() { arm-none-eabi-size "$dir/$1" | awk 'NR==2 {print $1 + $2, $2 + $3}'; }
read -r base_flash base_ram < <(size baseline)
printf '%-12s %8s %8s   (bytes over the baseline image)\n' image flash ram
for b in decode_only forward policy; do
    read -r flash ram < <(size "$b")
    printf '%-12s %8d %8d\n' "$b" $((flash - base_flash)) $((ram - base_ram))
done
