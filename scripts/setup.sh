#!/usr/bin/env bash
# Installs what metasurf needs to build and test on a fresh Debian machine: a C toolchain, Mesa's
# software Vulkan driver (lavapipe, with the Vulkan loader) for machines without a GPU, a virtual
# X display (Xvfb) and the X libraries the viewer's window opens at run time, and, if cargo is
# missing, Rust through rustup. Safe to run again; it skips what is there.
set -euo pipefail
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
if ! command -v cc >/dev/null 2>&1 || ! command -v pkg-config >/dev/null 2>&1; then
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq build-essential pkg-config curl ca-certificates >/dev/null
fi
# A Vulkan driver: the machine's own GPU driver, or lavapipe (mesa-vulkan-drivers) where none is.
if ! ldconfig -p 2>/dev/null | grep -q 'libvulkan.so.1' || ! ls /usr/share/vulkan/icd.d/*.json >/dev/null 2>&1; then
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq mesa-vulkan-drivers libvulkan1 >/dev/null
fi
# The viewer (metasurf view): winit loads libX11, libXcursor, libXrandr, libXi and
# libxkbcommon-x11 when a window opens; the tests open one under Xvfb.
if ! command -v xvfb-run >/dev/null 2>&1 || ! ldconfig -p 2>/dev/null | grep -q 'libxkbcommon-x11.so.0'; then
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq xvfb xauth libxkbcommon-x11-0 libxcursor1 libxrandr2 libxi6 >/dev/null
fi
if ! command -v cargo >/dev/null 2>&1; then
  if [ -x "$HOME/.cargo/bin/cargo" ]; then
    echo "cargo is in ~/.cargo/bin: run 'source ~/.cargo/env' or open a new shell" >&2
  else
    curl --proto '=https' --tlsv1.2 -sSf https://sh.rustup.rs | sh -s -- -y --profile minimal
  fi
  # shellcheck disable=SC1091
  . "$HOME/.cargo/env"
fi
need="1.87"
have=$(rustc --version | awk '{print $2}')
if [ "$(printf '%s\n%s\n' "$need" "$have" | sort -V | head -n1)" != "$need" ]; then
  echo "rustc $have is older than $need: run 'rustup update stable'" >&2
  exit 1
fi
