#!/usr/bin/env bash
# The instruction-set choice side by side: the default build (build/, FLEETMPC_ARCH=auto, i.e.
# x86-64-v3 where the host runs it) against a baseline build with the compiler's default
# instruction set (build-default/, FLEETMPC_ARCH=default), alternating REPEAT runs of
# `fleetmpc bench` on each case, then the median over runs of each run's median and p99 and the
# ratio of the medians. Release builds.
#   REPEAT=5 tools/bench_arch.sh
set -euo pipefail
cd "$(dirname "$0")/.."
repeat=${REPEAT:-5}
tools/ensure_built.sh build >/dev/null
cmake -S . -B build-default -DCMAKE_BUILD_TYPE=Release -DFLEETMPC_ARCH=default \
  -DFLEETMPC_BUILD_TESTS=OFF -DFLEETMPC_BUILD_BENCHMARKS=OFF >/dev/null
tools/ensure_built.sh build-default >/dev/null
echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), $(uname -r)"
cases=("config/paper_square.yaml" "config/paper_avoidance_moving.yaml"
  "--drones 10 --no-bias" "--drones 20 --no-bias" "config/factory_map.yaml")
out=$(mktemp)
for c in "${cases[@]}"; do
  for _ in $(seq "$repeat"); do
    for b in build build-default; do
      # shellcheck disable=SC2086  # the case is a word list on purpose
      j=$("$b/src/fleetmpc" bench $c --json 2>/dev/null)
      printf '%s\t%s\t%s\n' "$c" "$b" "$j" >> "$out"
    done
  done
done
/usr/bin/python3 tools/side_by_side.py "$out" --baseline build-default
rm -f "$out"
