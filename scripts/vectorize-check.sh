#!/usr/bin/env bash
# Whether the pinned toolchain still needs `-C no-vectorize-loops`
# (.cargo/config.toml): builds the library, its unit tests and every test
# target with loop vectorization on, in a target directory of its own.
# An empty CARGO_ENCODED_RUSTFLAGS replaces the config's flags, so every
# dependency builds again (about 6 minutes on 2 idle cores). A clean exit
# means the flag can go; an LLVM crash names the target it hit.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${VECTORIZE_CHECK_DIR:-target/vectorize-check}"
rustc --version
CARGO_ENCODED_RUSTFLAGS= cargo build --release --lib --tests
echo "vectorize-check: every target built with loop vectorization on"
