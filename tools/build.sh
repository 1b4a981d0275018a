#!/usr/bin/env bash
# Configures and builds fleetmpc (Release, -O3) into build/. Extra arguments go to cmake.
# Prints the instruction set chosen (FLEETMPC_ARCH, CMakeLists.txt).
set -euo pipefail
cd "$(dirname "$0")/.."
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release "$@" | { grep '^-- fleetmpc:' || true; }
cmake --build build -j"$(nproc)"
