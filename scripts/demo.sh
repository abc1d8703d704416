#!/usr/bin/env bash
# The README's main job: installs Debian's colmap when it is missing (the demo runs SfM with it),
# then runs `photofuse demo` on its embedded default. Usage: bash scripts/demo.sh [OUT_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
if ! command -v colmap >/dev/null 2>&1; then
  echo "installing: colmap (Debian package, for the SfM stage)"
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -q
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends colmap
fi
cargo run --release -- demo --out "${1:-demo_out}"
