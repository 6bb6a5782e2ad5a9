#!/usr/bin/env bash
# The whole test suite on a fresh Debian/Ubuntu machine that has only rustup:
# installs what the tests need, then runs `cargo test --workspace --release`.
#
# It installs (only what is missing):
#   - the Rust target thumbv7em-none-eabihf (rustup; the firmware tests build for it)
#   - Debian packages qemu-system-arm (the firmware runs under emulation) and
#     binutils-arm-none-eabi (arm-none-eabi-size), gcc-arm-none-eabi and
#     libnewlib-arm-none-eabi (the C example), with apt-get: this needs
#     root, or sudo.
#   - Debian package coinor-libipopt-dev (IPOPT 3.11 with MUMPS) for the
#     optimal-control tests (`cargo test -p trainer --features oc`), run after
#     the workspace tests when no extra arguments are given.
#   - the Python bindings (python/, docs/python.md), run after the workspace
#     tests when no extra arguments are given: a virtual environment in
#     target/pyenv (python3 -m venv; needs python3 >= 3.9 with venv, and PyPI
#     for maturin, numpy, gymnasium, pytest), the wheel built from ./python
#     into it, then `pytest python/tests` (measured on the shared 2-core VM:
#     20–40 s with the extension built, about 1 min after a change to its
#     Rust code; in a fresh clone about 5 min: the venv, the extension's
#     first build, then the tests themselves in under 10 s).
# Extra arguments go to `cargo test` (e.g. `scripts/test.sh -p glider-core`).
set -euo pipefail
cd "$(dirname "$0")/.."

rustup target add thumbv7em-none-eabihf

missing=()
command -v qemu-system-arm >/dev/null || missing+=(qemu-system-arm)
command -v arm-none-eabi-size >/dev/null || missing+=(binutils-arm-none-eabi)
[ -e /usr/include/coin/IpStdCInterface.h ] || missing+=(coinor-libipopt-dev)
# The C example (firmware/c-example): arm-none-eabi-gcc with newlib for QEMU,
# the host's cc for the same C test on the host.
command -v arm-none-eabi-gcc >/dev/null || missing+=(gcc-arm-none-eabi libnewlib-arm-none-eabi)
command -v cc >/dev/null || missing+=(gcc libc6-dev)
command -v c++ >/dev/null || missing+=(g++)
if [ ${#missing[@]} -gt 0 ]; then
  if [ "$(id -u)" -eq 0 ]; then
    apt=(apt-get)
  elif command -v sudo >/dev/null; then
    apt=(sudo apt-get)
  else
    echo "error: the tests need the Debian packages ${missing[*]}; run this script as root (apt-get) or install them" >&2
    exit 1
  fi
  echo "installing ${missing[*]} with apt-get" >&2
  export DEBIAN_FRONTEND=noninteractive
  "${apt[@]}" update -qq
  "${apt[@]}" install -y -qq "${missing[@]}" >/dev/null
fi

cargo test --workspace --release "$@"
if [ $# -eq 0 ]; then
  cargo test --release -p trainer --features oc --lib --test oc
  scripts/test-python.sh
fi
