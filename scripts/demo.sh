#!/usr/bin/env bash
# Set up, build, then the main job: what device asperity runs on, and a
# rendered test image.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
source scripts/env.sh
cargo build --release
bin=target/release/asperity
mkdir -p out
"$bin" info
"$bin" selftest --validation -o out/selftest.png --size 256x256 --level 8
echo "demo: wrote out/selftest.png"
