#!/usr/bin/env bash
# The trade-off study: every registered technique on the shipped scenes, cost
# against error, into out/bench (resumable: rerun to finish an interrupted
# sweep). `scripts/bench.sh --quick` runs the [quick] variant (at most 60
# configurations at 256x256) into out/bench-quick. Extra arguments go to
# `asperity bench` (e.g. --limit N).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
source scripts/env.sh
out=out/bench
args=()
for a in "$@"; do
  if [[ $a == --quick ]]; then out=out/bench-quick; fi
  args+=("$a")
done
echo "bench: LP_NUM_THREADS=$LP_NUM_THREADS commit $(git rev-parse --short HEAD 2>/dev/null || echo unknown)"
cargo build --release --bin asperity
target="${CARGO_TARGET_DIR:-target}"
start=$(date +%s)
"$target/release/asperity" bench assets/sweeps/tradeoff.toml -o "$out" --resume "${args[@]}"
echo "bench: sweep took $(( $(date +%s) - start )) s; results in $out (frontier.md, claims.md, *.png)"
