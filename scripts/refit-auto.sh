#!/usr/bin/env bash
# Refits the shipped auto profile (assets/profiles/lavapipe.json) with the
# current shaders, then checks it on the held-out views: the profile sweep
# (assets/sweeps/profile.toml, 3240 configurations) into OUT/profile-sweep,
# `asperity profile` over its rows into the shipped file, the held-out check
# (assets/sweeps/auto-check.toml, 1500 configurations, which does not depend
# on the profile) into OUT/auto-check, and the check's auto.md rewritten from
# its rows with the new profile. Both sweeps resume: rerun the script to
# finish an interrupted run, or point OUT at an existing run's folder.
#
#   scripts/refit-auto.sh [OUT]     (default out/refit-auto)
#
# Then read OUT/auto-check/auto.md (met share, median and largest cost over
# the oracle at 1 and 0.5 px) and run `cargo nextest run --release --test auto`.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
out="${1:-out/refit-auto}"
echo "refit-auto: LP_NUM_THREADS=$LP_NUM_THREADS commit $(git rev-parse --short HEAD 2>/dev/null || echo unknown)"
cargo build --release --bin asperity
bin="${CARGO_TARGET_DIR:-target}/release/asperity"
start=$(date +%s)
"$bin" bench assets/sweeps/profile.toml -o "$out/profile-sweep" --resume
swept=$(date +%s)
echo "refit-auto: profile sweep took $(( swept - start )) s"
"$bin" profile assets/sweeps/profile.toml "$out/profile-sweep" -o assets/profiles/lavapipe.json
# The library compiles the shipped profile in: rebuild before the check reads it.
cargo build --release --bin asperity
"$bin" bench assets/sweeps/auto-check.toml -o "$out/auto-check" --resume
echo "refit-auto: held-out check took $(( $(date +%s) - swept )) s; figures in $out/auto-check/auto.md"
