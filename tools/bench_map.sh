#!/usr/bin/env bash
# What the map term costs in time (mapping issue: at most +30 % on one drone, +15 % on ten):
# `fleetmpc bench` on each map scenario with and without its map term (--no-map), alternating,
# REPEAT runs each, then the median over runs of each run's median and p99 and the ratio of the
# medians. The same solver updates are timed either way; the paths differ (without the map the
# drones fly through it), so callgrind_update.sh gives the instruction ratio beside it.
#   REPEAT=5 tools/bench_map.sh [SCENARIO ...]   (default: paper_avoidance_map factory_map)
set -euo pipefail
cd "$(dirname "$0")/.."
repeat=${REPEAT:-5}
tools/build.sh >/dev/null
echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), $(uname -r)"
out=$(mktemp)
for s in "${@:-paper_avoidance_map factory_map}"; do
  for name in $s; do
    for _ in $(seq "$repeat"); do
      for flag in "" --no-map; do
        # shellcheck disable=SC2086  # an empty flag is no argument
        j=$(./build/src/fleetmpc bench "config/$name.yaml" $flag --json)
        printf '%s\t%s\t%s\n' "$name" "${flag:-map}" "$j" >> "$out"
      done
    done
  done
done
/usr/bin/python3 tools/side_by_side.py "$out" --baseline=--no-map --case-title scenario
rm -f "$out"
