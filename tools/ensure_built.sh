#!/usr/bin/env bash
# Builds the fleetmpc CLI of a build directory and prints its path. build/ (the default) is
# configured and built by tools/build.sh; any other directory (the measuring scripts' BUILD=...,
# e.g. one configured with -DFLEETMPC_ARCH=default as a side-by-side baseline) must be configured
# already and is only built.
#   cli=$(tools/ensure_built.sh [DIR])
set -euo pipefail
cd "$(dirname "$0")/.."
dir=${1:-build}
if [[ "$dir" == build ]]; then
  tools/build.sh >/dev/null
else
  cmake --build "$dir" -j"$(nproc)" --target fleetmpc >/dev/null
fi
echo "$PWD/$dir/src/fleetmpc"
