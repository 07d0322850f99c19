#!/usr/bin/env bash
# Re-render the stored references (tests/references/<scene>__<technique>.png,
# tests/references/extras/<technique>__<feature>.png for the relief extras, and
# tests/references/host/host-engine.png for the host-engine example,
# tests/references/viewer/ci-*.png for the viewer's CI session under Xvfb)
# on this machine, then list which ones changed. Review the images before
# committing them: a blessed reference is what every later run must match.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
export LP_NUM_THREADS=2
ASPERITY_BLESS=1 cargo test --release --test references -- --nocapture
ASPERITY_BLESS=1 cargo test --release --test relief_extras each_feature_on -- --nocapture
ASPERITY_BLESS=1 cargo test --release --test host host_frames_match -- --nocapture
ASPERITY_BLESS=1 cargo test --release --test viewer the_ci_session -- --nocapture
echo "bless: changed references (git status --short --untracked-files=all tests/references):"
git status --short --untracked-files=all tests/references
