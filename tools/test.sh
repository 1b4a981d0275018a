#!/usr/bin/env bash
# Set-up, Release build and every test through ctest. This is the command CI runs.
set -euo pipefail
cd "$(dirname "$0")/.."
tools/setup.sh
tools/build.sh
cd build
ctest --output-on-failure -j"$(nproc)"
