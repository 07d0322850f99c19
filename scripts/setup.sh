#!/usr/bin/env bash
# Idempotent set-up for a Debian 12 machine: installs only what is missing.
#   lavapipe (mesa-vulkan-drivers), the Vulkan loader, validation layers and
#   tools; Debian's static shaderc, glslang and SPIRV-Tools archives (see
#   build.rs: the 20-second shaderc route); glslc for checking shaders by hand;
#   fontconfig headers and DejaVu fonts for the benchmark's plots; Xvfb and
#   the X11 keymap library winit loads, for the viewer's tests (tests/viewer.rs);
#   Debian's chromium, which tests/report.rs runs headless on a sweep's report.html.
set -euo pipefail

packages=(
  mesa-vulkan-drivers libvulkan1 vulkan-validationlayers vulkan-tools
  libshaderc-dev glslang-dev spirv-tools glslc
  pkg-config libfontconfig1-dev fonts-dejavu-core
  xvfb libxkbcommon-x11-0
  chromium
)

say() { echo "setup: $*"; }

if ! command -v cargo >/dev/null 2>&1; then
  say "cargo not found: install Rust 1.85 or newer (edition 2024) with rustup" >&2
  exit 1
fi
rust_version=$(rustc --version | awk '{print $2}')
IFS=. read -r major minor _ <<<"$rust_version"
if (( major < 1 || (major == 1 && minor < 85) )); then
  say "rustc $rust_version is too old: edition 2024 needs 1.85 or newer" >&2
  exit 1
fi
say "rustc $rust_version is new enough"

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if (( ${#missing[@]} == 0 )); then
  say "all ${#packages[@]} Debian packages already installed"
else
  say "installing: ${missing[*]}"
  sudo=""
  if [[ $(id -u) -ne 0 ]]; then
    if command -v sudo >/dev/null 2>&1; then sudo="sudo"; else
      say "not root and no sudo: install ${missing[*]} by hand" >&2; exit 1; fi
  fi
  export DEBIAN_FRONTEND=noninteractive
  if ! $sudo apt-get update -qq; then
    say "apt-get update failed (no network or no package mirror?)" >&2; exit 1
  fi
  if ! $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null; then
    say "apt-get install failed for: ${missing[*]}" >&2; exit 1
  fi
  say "installed ${#missing[@]} package(s)"
fi

for f in /usr/lib/x86_64-linux-gnu/libshaderc_combined.a /usr/lib/x86_64-linux-gnu/libglslang.a \
         /usr/lib/x86_64-linux-gnu/libSPIRV-Tools-opt.a; do
  [[ -f $f ]] || { say "expected $f after install; shaderc cannot link" >&2; exit 1; }
done
if ! ls /usr/share/vulkan/icd.d/lvp_icd.*.json >/dev/null 2>&1; then
  say "lavapipe's ICD file is missing under /usr/share/vulkan/icd.d" >&2; exit 1
fi
say "ready: lavapipe, validation layers and the static shaderc toolchain"
