#!/usr/bin/env bash
# Solver-update timing for the README: `fleetmpc bench` on each paper scenario, REPEAT runs each,
# over the scenario's own length (UPDATES=0), printing the median over runs of each run's median and
# p99, and the largest max. Release build.
set -euo pipefail
cd "$(dirname "$0")/.."
# BUILD: another configured build directory to measure (tools/ensure_built.sh).
cli=$(tools/ensure_built.sh "${BUILD:-build}")
updates=${UPDATES:-0}
repeat=${REPEAT:-5}
echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), $(uname -r)"
for s in paper_square paper_avoidance paper_avoidance_moving safe_avoidance; do
  runs=()
  for _ in $(seq "$repeat"); do
    runs+=("$("$cli" bench "config/$s.yaml" --updates "$updates" --json)")
  done
  printf '%s\n' "${runs[@]}" | /usr/bin/python3 -c '
import json, statistics, sys
rows = [json.loads(l) for l in sys.stdin if l.strip()]
med = statistics.median(r["solve_us"]["median"] for r in rows)
p99 = statistics.median(r["solve_us"]["p99"] for r in rows)
mx = max(r["solve_us"]["max"] for r in rows)
name, n = rows[0]["scenario"], rows[0]["updates"]
print("%-24s updates %6d x %d runs: median %7.2f us  p99 %7.2f us  max %8.2f us" % (name, n, len(rows), med, p99, mx))'
done
