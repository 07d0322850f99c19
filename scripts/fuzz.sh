#!/usr/bin/env bash
# Fuzz the scene parser, the PNG height-map loader, the glTF importer (a
# document and its buffer), the auto profile and results.jsonl lines for a
# bounded time.
#
#   scripts/fuzz.sh [SECONDS_PER_TARGET]   (default 60)
#
# With a nightly toolchain, cargo-fuzz (installed here with `cargo install
# cargo-fuzz` if missing) runs the five libFuzzer targets in fuzz/ (scene_parser,
# height_map, gltf_import, profile, results_line), each for SECONDS_PER_TARGET,
# starting from the committed seed
# corpus in fuzz/corpus/ and the target's token dictionary in fuzz/dict/ (new
# inputs it finds go to fuzz/corpus/*/ too;
# commit the small interesting ones, crashes land in fuzz/artifacts/).
#
# cargo-fuzz needs nightly (-Z sanitizer flags). Where nightly or cargo-fuzz
# cannot be had, this falls back to the stable property tests in
# tests/fuzz_corpus.rs: the same five entry points, the same corpus, fixed-seed
# mutations (bit flips, truncations, insertions, splices), with the
# iteration count scaled to roughly fill the time. That is a deterministic
# mutation run, not coverage-guided fuzzing; the script says which one ran.
# ASPERITY_FUZZ_FALLBACK=1 forces the fallback.
set -euo pipefail
cd "$(dirname "$0")/.."
secs="${1:-60}"

has_nightly() {
  command -v rustup >/dev/null 2>&1 && rustup run nightly rustc --version >/dev/null 2>&1
}

if [[ -n "${ASPERITY_FUZZ_FALLBACK:-}" ]]; then
  echo "fuzz: ASPERITY_FUZZ_FALLBACK set; running the property tests"
elif has_nightly; then
  if ! cargo fuzz --version >/dev/null 2>&1; then
    echo "fuzz: installing cargo-fuzz"
    cargo install cargo-fuzz || echo "fuzz: cargo install cargo-fuzz failed"
  fi
  if cargo fuzz --version >/dev/null 2>&1; then
    for target in scene_parser height_map gltf_import profile results_line; do
      echo "fuzz: cargo +nightly fuzz run $target for ${secs} s"
      dict=()
      [[ -f "fuzz/dict/$target.dict" ]] && dict=(-dict="dict/$target.dict")
      (cd fuzz && cargo +nightly fuzz run "$target" "corpus/$target" -- \
        -max_total_time="$secs" -max_len=65536 -rss_limit_mb=2048 "${dict[@]}")
    done
    echo "fuzz: libFuzzer runs finished without a crash"
    exit 0
  fi
  echo "fuzz: nightly found but no cargo-fuzz; falling back to the property tests"
else
  echo "fuzz: no nightly toolchain (cargo-fuzz needs one); falling back to the property tests"
fi

# About 5 000 mutations per corpus file per second of CPU (measured: 2.9
# million over the scene and map targets' 29 seeds in 19 s; the glTF,
# profile and results seeds take an eighth and a quarter of the count), so
# this takes roughly SECONDS_PER_TARGET in all.
iters=$(( secs * 5000 ))
echo "fuzz: ASPERITY_FUZZ_ITERS=$iters cargo test --release --test fuzz_corpus"
ASPERITY_FUZZ_ITERS="$iters" cargo test --release --test fuzz_corpus -- --nocapture
echo "fuzz: property-test fallback finished (deterministic mutations, not coverage-guided)"
