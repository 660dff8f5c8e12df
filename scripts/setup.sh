#!/usr/bin/env bash
# Install the system packages dembreak needs (Debian/Ubuntu): HDF5 headers and library,
# pkg-config (to find them) and the HDF5 command-line tools (h5dump, h5ls) for inspecting files.
set -euo pipefail
need=()
pkg-config --exists hdf5 2>/dev/null || need+=(libhdf5-dev pkg-config)
command -v h5dump >/dev/null 2>&1 || need+=(hdf5-tools)
if [ ${#need[@]} -gt 0 ]; then
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${need[@]}"
fi
command -v cargo >/dev/null || { echo "setup: cargo (Rust) is required: https://rustup.rs" >&2; exit 1; }
# The test command also checks formatting and lints.
for c in clippy fmt; do
  if ! cargo "$c" --version >/dev/null 2>&1; then
    comp=$([ "$c" = fmt ] && echo rustfmt || echo clippy)
    rustup component add "$comp" || { echo "setup: cargo $c is required (rustup component add $comp)" >&2; exit 1; }
  fi
done
