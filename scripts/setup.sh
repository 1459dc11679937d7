#!/usr/bin/env bash
# Installs every Debian package the build, the tests and the scripts need.
# Idempotent: packages already present are skipped without touching apt.
# clang and its runtime (libFuzzer) are for scripts/fuzz.sh; ccache lets the
# three builds of CI reuse what an earlier run compiled. The Arm toolchain and
# QEMU are for scripts/embedded.sh (the C export on the Crazyflie's MCU);
# pybind11, the Python headers and pytest for the Python package (python/);
# Chromium for the ground-station page's browser test; nginx and its stream
# module for scripts/cluster.sh (replicas behind nginx).
set -euo pipefail

packages=(
  cmake ninja-build g++ pkg-config git ca-certificates
  libeigen3-dev libboost-dev libcgal-dev libgmp-dev libmpfr-dev
  libcpp-httplib-dev libgtest-dev libgmock-dev libbenchmark-dev
  nlohmann-json3-dev libcli11-dev libzstd-dev libglpk-dev
  clang-format curl python3 python3-matplotlib python3-numpy
  clang libclang-rt-14-dev ccache
  gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm
  pybind11-dev python3-dev python3-pytest chromium
  nginx libnginx-mod-stream
)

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
