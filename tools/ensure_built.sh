#!/usr/bin/env bash
# Builds the fleetmpc CLI of a build directory (that target only, not the tests) and prints its
# path. build/ (the default) is configured as tools/build.sh does when it is not yet; any other
# directory (the measuring scripts' BUILD=..., e.g. one configured with -DFLEETMPC_ARCH=default
# as a side-by-side baseline) must be configured already.
#   cli=$(tools/ensure_built.sh [DIR])
set -euo pipefail
cd "$(dirname "$0")/.."
dir=${1:-build}
if [[ "$dir" == build && ! -f build/CMakeCache.txt ]]; then
  cmake -S . -B build -DCMAKE_BUILD_TYPE=Release >/dev/null
fi
cmake --build "$dir" -j"$(nproc)" --target fleetmpc >/dev/null
echo "$PWD/$dir/src/fleetmpc"
