#!/usr/bin/env bash
# Fleet benchmark for the README (fleet issue): solve time per update against fleet size M on the
# antipodal circle (fixed number of updates, pruning on and off; medians over REPEAT runs of each
# run's median and p99), written as JSON and plotted
# log-log; M = 10 and 20 without the lateral bias at kmax 6 and 10; then every arena scenario in
# full with its separation, arrivals and residual (tools/bench_fleet_kmax.sh: at several kmax).
# Release build. Output: out/bench_fleet.json, docs/fleet_scaling.png, a table on stdout.
#   DRONES=1,2,5,10,20,50,100 UPDATES=100 REPEAT=5 KMAX=6,10 tools/bench_fleet.sh
set -euo pipefail
cd "$(dirname "$0")/.."
tools/build.sh >/dev/null
drones=${DRONES:-1,2,5,10,20,50,100}
updates=${UPDATES:-100}
kmaxes=${KMAX:-6,10}  # the fleets' kmax and the paper's, one run of each per size
mkdir -p out docs
echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), $(uname -r)"
# REPEAT runs, merged into medians per fleet size (tools/median_runs.py).
repeat=${REPEAT:-5}
for i in $(seq "$repeat"); do
  ./build/src/fleetmpc bench --drones "$drones" --kmax "$kmaxes" --updates "$updates" --json \
    > "out/bench_fleet.$i.json"
done
/usr/bin/python3 tools/median_runs.py out/bench_fleet.json $(seq -f "out/bench_fleet.%g.json" "$repeat")
/usr/bin/python3 tools/plot_bench_fleet.py out/bench_fleet.json docs/fleet_scaling.png
# The stacked problem of the fleet issue's C/GMRES comparison (M drones, one sigmoid per pair, no
# lateral bias), pruning on: at the arenas' kmax (6) and at the paper's 10, REPEAT alternating
# runs, medians over runs and the ratio against kmax 10.
echo "M=10 and 20 without the lateral bias (pruning on), $repeat alternating runs:"
runs=$(mktemp)
for m in 10 20; do
  for _ in $(seq "$repeat"); do
    for k in 6 10; do
      j=$(./build/src/fleetmpc bench --drones "$m" --no-bias --kmax "$k" --updates "$updates" \
        --json 2>/dev/null)
      printf '%s\t%s\t%s\n' "M=$m" "kmax $k" "$j" >> "$runs"
    done
  done
done
/usr/bin/python3 tools/side_by_side.py "$runs" --baseline "kmax 10" --case-title drones
rm -f "$runs"
echo
printf '%-16s %7s %9s %9s %10s %11s %11s %10s\n' scenario drones arrived last_s min_sep_m solve_med_us solve_p99_us res_p95
for s in arena_swap4 arena_circle8 arena_circle20 arena_factory16 arena_circle50; do
  ./build/src/fleetmpc run "config/$s.yaml" --out "out/$s" --force --quiet > /dev/null || test $? -eq 3  # 3: not all arrived (counted below)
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
