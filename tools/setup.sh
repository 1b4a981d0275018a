#!/usr/bin/env bash
# Installs the Debian packages fleetmpc needs to build, test and plot. Idempotent: apt-get runs
# only when a package is missing. Run as root (or with sudo available).
set -euo pipefail
packages=(
  build-essential cmake pkg-config
  clang libclang-rt-14-dev
  libeigen3-dev libyaml-cpp-dev nlohmann-json3-dev libcli11-dev
  libgtest-dev libbenchmark-dev
  liboctomap-dev libdynamicedt3d-dev
  cyclonedds-dev cyclonedds-tools openssl
  python3 python3-matplotlib
)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "[setup] all ${#packages[@]} packages present"
  exit 0
fi
echo "[setup] installing: ${missing[*]}"
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
