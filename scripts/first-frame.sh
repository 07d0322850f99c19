#!/usr/bin/env bash
# First frame of a new process, per cache state (the fixed cost of a
# one-shot render: shaderc, pipelines, maps): the wall time of
# `asperity render assets/scenes/bricks-plane.toml --technique pom --size
# 256x256` (median of N runs, default 5), and from --explain the shaderc
# compile and pipeline creation milliseconds (medians), with
#   cold:           Mesa's shader cache and asperity's both empty
#   mesa-warm:      Mesa's warm, asperity's empty
#   asperity-warm:  Mesa's off (MESA_SHADER_CACHE_DISABLE=true), asperity's warm
#   both-warm:      both warm
# Usage: scripts/first-frame.sh [N] (builds the release binary first unless
# ASPERITY_BIN names one). Validation is off, LP_NUM_THREADS as scripts/env.sh.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
runs="${1:-5}"
target="${CARGO_TARGET_DIR:-target}"
bin="${ASPERITY_BIN:-}"
if [[ -z $bin ]]; then
  cargo build --release --bin asperity >&2
  bin="$target/release/asperity"
fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
scene=assets/scenes/bricks-plane.toml
median() { sort -g | awk '{a[NR]=$1} END {if (NR%2) print a[(NR+1)/2]; else print (a[NR/2]+a[NR/2+1])/2}'; }

# One render with the given Mesa and asperity cache folders; prints
# "wall_s compile_ms pipeline_ms".
one() {
  local mesa=$1 cache=$2; shift 2
  local start end out
  start=$(date +%s.%N)
  out=$(env "$@" MESA_SHADER_CACHE_DIR="$mesa" ASPERITY_CACHE_DIR="$cache" \
    "$bin" render "$scene" --technique pom --size 256x256 -o "$tmp/x.png" --explain)
  end=$(date +%s.%N)
  local compile pipeline
  compile=$(awk '/^    (compile|shader cache) /{s+=$(NF-1)} END {printf "%.1f", s}' <<<"$out")
  pipeline=$(awk '/^    pipeline /{s+=$(NF-1)} END {printf "%.1f", s}' <<<"$out")
  echo "$(echo "$end - $start" | bc) $compile $pipeline"
}

# Each round runs every state once (interleaved, so a noisy moment on a
# shared machine spreads over all of them); a cold run gets fresh folders.
names=(cold mesa-warm asperity-warm both-warm)
declare -A rows
round() {
  local i=$1
  rows[cold]+="$(one "$tmp/mesa-cold-$i" "$tmp/cache-cold-$i")"$'\n'
  rows[mesa-warm]+="$(one "$tmp/mesa-warm" "$tmp/cache-mesa-warm-$i")"$'\n'
  rows[asperity-warm]+="$(one "$tmp/mesa-off" "$tmp/cache-warm" MESA_SHADER_CACHE_DISABLE=true)"$'\n'
  rows[both-warm]+="$(one "$tmp/mesa-warm" "$tmp/cache-warm")"$'\n'
}

report() {
  local name=$1 r=${rows[$1]}
  local wall compile pipeline all
  wall=$(awk 'NF {print $1}' <<<"$r" | median)
  compile=$(awk 'NF {print $2}' <<<"$r" | median)
  pipeline=$(awk 'NF {print $3}' <<<"$r" | median)
  all=$(awk 'NF {printf "%.2f ", $1}' <<<"$r")
  printf '%-14s wall %6.3f s (runs: %s)  shaders %7.1f ms  pipeline %6.1f ms\n' \
    "$name" "$wall" "$all" "$compile" "$pipeline"
}

echo "first frame: $($bin --version), LP_NUM_THREADS=$LP_NUM_THREADS, $runs runs per state"
# Warm both caches once.
one "$tmp/mesa-warm" "$tmp/cache-warm" >/dev/null
for ((i = 0; i < runs; i++)); do round "$i"; done
for n in "${names[@]}"; do report "$n"; done
