#!/usr/bin/env bash
# Solver-update timing for the README: `fleetmpc bench` on each paper scenario over its own length
# (UPDATES=0), REPEAT runs each, alternating the scenario's settings (GMRES stops at
# gmres_tolerance, default 1e-4) with the paper's fixed kmax (--gmres-tolerance 0) side by side:
# the median over runs of each run's median and p99, the largest max, the median GMRES iterations
# per update, and the ratio of the medians. Release build.
#   REPEAT=5 UPDATES=0 BUILD=build tools/bench.sh
set -euo pipefail
cd "$(dirname "$0")/.."
# BUILD: another configured build directory to measure (tools/ensure_built.sh).
cli=$(tools/ensure_built.sh "${BUILD:-build}")
updates=${UPDATES:-0}
repeat=${REPEAT:-5}
echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), $(uname -r)"
out=$(mktemp)
for s in paper_square paper_avoidance paper_avoidance_moving safe_avoidance; do
  for _ in $(seq "$repeat"); do
    for variant in "default" "fixed kmax"; do
      args=()
      [[ $variant == default ]] || args=(--gmres-tolerance 0)
      j=$("$cli" bench "config/$s.yaml" --updates "$updates" "${args[@]}" --json)
      printf '%s\t%s\t%s\n' "$s" "$variant" "$j" >> "$out"
    done
  done
done
/usr/bin/python3 tools/side_by_side.py "$out" --baseline "fixed kmax" --case-title scenario
rm -f "$out"
