#!/usr/bin/env bash
# Installs the Debian 12 packages lcollision needs. Idempotent: when everything is present it
# only checks (well under a second). Needs root (or sudo) for the installation itself.
set -euo pipefail
packages=(
  build-essential cmake ninja-build pkg-config git
  libeigen3-dev libtbb-dev libgmp-dev libmpfr-dev libboost-dev
  libfcl-dev libcgal-dev
  libcli11-dev nlohmann-json3-dev
  libtorch-dev libopenblas0-pthread
  libhdf5-dev zlib1g-dev
  libnlopt-cxx-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  chromium  # headless-browser test of the HTML report (tests/report)
  pybind11-dev python3-dev python3-numpy python3-torch python3-pytest
)
# `setup.sh fuzz`: only the libFuzzer toolchain (clang-14 and its runtimes; scripts/fuzz.sh
# asks for it, the normal build does not need it).
if [ "${1:-}" = "fuzz" ]; then
  packages=(clang-14 libclang-rt-14-dev llvm-14)
fi
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all ${#packages[@]} packages present"
  exit 0
fi
echo "setup: installing ${missing[*]}"
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
