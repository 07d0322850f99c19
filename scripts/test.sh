#!/usr/bin/env bash
# Set up, then run the whole suite (release profile, validation on in every GPU test).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
source scripts/env.sh
echo "test: LP_NUM_THREADS=$LP_NUM_THREADS commit $(git rev-parse --short HEAD 2>/dev/null || echo none)"
start=$(date +%s)
cargo build --release --all-targets
# The host-engine example: its own package depending on asperity by path with
# default-features = false and `metrics` (docs/embedding.md), built as a dependent crate
# and run from a folder outside the source tree, validation on.
cargo build --release --manifest-path examples/host-engine/Cargo.toml
host_bin="$(cd "${CARGO_TARGET_DIR:-examples/host-engine/target}" && pwd)/release/host-engine"
host_out="$(mktemp -d)"
(cd "$host_out" && env -u ASPERITY_GLSL_DIR "$host_bin" "$OLDPWD/examples/host-engine/scene.toml" host-engine.png)
# The same host with a VkRenderPass main pass, on a device without dynamicRendering (~1.5 s).
(cd "$host_out" && env -u ASPERITY_GLSL_DIR "$host_bin" "$OLDPWD/examples/host-engine/scene.toml" host-engine.png --render-pass)
# Objects and lights moved per frame; the last frame against the scene prepared there.
(cd "$host_out" && env -u ASPERITY_GLSL_DIR "$host_bin" "$OLDPWD/examples/host-engine/scene.toml" animate.png --animate 8)
# pom on the engine's own cube vertex buffer with its own height image (HostResources).
(cd "$host_out" && env -u ASPERITY_GLSL_DIR "$host_bin" "$OLDPWD/examples/host-engine/scene.toml" host-mesh.png --host-mesh)
# The engine's shadow map of its sun: its cube and asperity's relief cast (record_depth); the cube and the relief (a shading hook) receive.
(cd "$host_out" && env -u ASPERITY_GLSL_DIR "$host_bin" "$OLDPWD/examples/host-engine/scene.toml" shadows.png --shadows)
# A deferred engine: asperity's relief into the engine's G-buffer through a shading
# hook, lit in the engine's own pass, against the forward path (FLIP mean <= 0.01).
(cd "$host_out" && env -u ASPERITY_GLSL_DIR "$host_bin" "$OLDPWD/examples/host-engine/scene.toml" deferred.png --deferred)
rm -rf "$host_out"
built=$(date +%s)
echo "test: build took $((built - start)) s"
if cargo nextest --version >/dev/null 2>&1; then
  cargo nextest run --release --profile ci "$@"
  # nextest runs no doctests: the crate-level example renders on lavapipe.
  cargo test --release --doc "$@"
else
  cargo test --release "$@"
fi
# The public docs build without a warning (no link to a private item, none
# broken); rustdoc only, the dependencies are the build's.
doc_start=$(date +%s)
RUSTDOCFLAGS="-D warnings" cargo doc --no-deps --release
echo "test: docs took $(( $(date +%s) - doc_start )) s"
echo "test: suite took $(( $(date +%s) - built )) s after the build"
