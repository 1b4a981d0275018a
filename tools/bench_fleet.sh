#!/usr/bin/env bash
# Fleet benchmark for the README (fleet issue): solve time per update against fleet size M on the
# antipodal circle (fixed number of updates, pruning on and off), written as JSON and plotted
# log-log; M = 10 and 20 without the lateral bias; then every arena scenario in full with its separation, arrivals and residual.
# Release build. Output: out/bench_fleet.json, docs/fleet_scaling.png, a table on stdout.
#   DRONES=1,2,5,10,20,50,100 UPDATES=100 tools/bench_fleet.sh
set -euo pipefail
cd "$(dirname "$0")/.."
tools/build.sh >/dev/null
drones=${DRONES:-1,2,5,10,20,50,100}
updates=${UPDATES:-100}
mkdir -p out docs
echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), $(uname -r)"
./build/src/fleetmpc bench --drones "$drones" --updates "$updates" --json > out/bench_fleet.json
/usr/bin/python3 tools/plot_bench_fleet.py out/bench_fleet.json docs/fleet_scaling.png
# The stacked problem of the fleet issue's C/GMRES comparison (M drones, one sigmoid per pair, no
# lateral bias), pruning on, side by side with the full problem.
echo "M=10 and 20 without the lateral bias (pruning on):"
./build/src/fleetmpc bench --drones 10,20 --updates "$updates" --no-bias --json |
  /usr/bin/python3 -c '
import json, sys
for r in json.load(sys.stdin)["runs"]:
    if r["pruning"]:
        print("  M=%3d  median %8.1f us  p99 %8.1f us" % (r["drones"], r["solve_us"]["median"], r["solve_us"]["p99"]))'
echo
printf '%-16s %7s %9s %9s %10s %11s %11s %10s\n' scenario drones arrived last_s min_sep_m solve_med_us solve_p99_us res_p95
for s in arena_swap4 arena_circle8 arena_circle20 arena_factory16 arena_circle50; do
  ./build/src/fleetmpc run "config/$s.yaml" --out "out/$s" --quiet > /dev/null
  /usr/bin/python3 - "out/$s/summary.json" <<'PY'
import json, sys
j = json.load(open(sys.argv[1]))
d = j["drones"]
last = max((x["arrival_s"] or float("nan")) for x in d)
print("%-16s %7d %5d/%-3d %9.1f %10.3f %11.1f %11.1f %10.2e" % (
    j["scenario"], len(d), sum(x["arrived"] for x in d), len(d), last, j["min_separation_m"],
    j["solve_us"]["median"], j["solve_us"]["p99"], j["residual"]["p95"]))
PY
done
