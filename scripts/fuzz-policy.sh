#!/usr/bin/env bash
# Structure-aware mutation fuzzing of the policy decoder's value checks
# (issue 18), on stable Rust: mutated fields of valid policies, re-encoded
# with a correct CRC (policy-runtime/fuzz/mutate.rs). Prints the input count,
# panics, accepted/rejected files and wrongly accepted files by broken rule;
# fails if there is a panic or a wrongly accepted file.
#
#   scripts/fuzz-policy.sh [N] [SEED]     (default N = 1000000, SEED = 1)
#
# The libFuzzer form of the same mutations (nightly, cargo-fuzz):
#   cd policy-runtime/fuzz && cargo +nightly fuzz run values
set -euo pipefail
cd "$(dirname "$0")/.."
cargo run --release -q -p policy-runtime --example fuzz_values -- "${1:-1000000}" "${2:-1}"
