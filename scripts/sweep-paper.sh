#!/usr/bin/env bash
# The paper's (rho*, beta) study (section 4, Fig. 3): plans the full grid
# {25, 50, 100, 200, 400, 800} x {0.025, 0.05, 0.1, 0.2, 0.4}, time and
# energy, seed 1 (60 cells) into $DIR (default results/sweep/) with $STEPS
# environment steps per cell (default 2,400,000: about 20 min per cell at
# (0.1, 200) with 2 threads on the idle 2-core development machine, so about 20 h
# for the grid with JOBS=1; see docs/sweep.md), runs every unfinished cell
# with `glider sweep run --jobs $JOBS`, then `glider sweep collect`. The
# time cells train with the default config, the energy cells with
# $ENERGY_CONFIG (default results/validation/energy.toml: γ 0.99 and a 2^17
# memory, with which the energy task perches; with its defaults it lands
# without perching).
#
# Resumable: killed (Ctrl-C, a session's end), run it again with the same
# settings; the plan is unchanged, finished cells are skipped and started
# ones resume from their checkpoints. It commits nothing; the large files of
# the run directories (checkpoints, per-episode logs) are ignored by
# results/sweep/.gitignore.
#
# Usage: [STEPS=N] [JOBS=J] [DIR=D] [ENERGY_CONFIG=F] scripts/sweep-paper.sh
set -euo pipefail
cd "$(dirname "$0")/.."
STEPS=${STEPS:-2400000}
JOBS=${JOBS:-1}
DIR=${DIR:-results/sweep}
ENERGY_CONFIG=${ENERGY_CONFIG:-results/validation/energy.toml}
cargo build --release -q -p trainer --bin glider
G=target/release/glider
"$G" sweep plan --dir "$DIR" --steps "$STEPS" --energy-config "$ENERGY_CONFIG"
"$G" sweep run --dir "$DIR" --jobs "$JOBS"
"$G" sweep collect --dir "$DIR"
