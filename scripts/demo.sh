#!/usr/bin/env bash
# Set up, build, then the main job: what device asperity runs on, a rendered
# test image, and the gallery of every technique on every shipped scene.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
source scripts/env.sh
cargo build --release
bin="${CARGO_TARGET_DIR:-target}/release/asperity"
mkdir -p out
"$bin" info
"$bin" selftest --validation -o out/selftest.png --size 256x256 --level 8
echo "demo: wrote out/selftest.png"
# Every registered technique on every shipped scene, and a labelled contact sheet.
"$bin" gallery --validation -o out/gallery
echo "demo: gallery in out/gallery/<scene>__<technique>.png"
echo "demo: contact sheet (rows = scenes, columns = techniques): out/gallery/contact-sheet.png"
# technique = "auto": the cheapest technique within 1 px p99 per object,
# chosen from the shipped profile, measured against the truth where the
# prediction is uncertain; --explain shows the features, what auto measured
# and the choice.
for e in 60 15; do
  "$bin" render --validation assets/scenes/bricks-plane.toml --set technique='"auto"' \
    --set camera.elevation_deg=$e -o out/auto-bricks-$e.png --explain | grep -E '^  (auto|  features|  measured|  chosen)'
  echo "demo: wrote out/auto-bricks-$e.png"
done
