#!/usr/bin/env bash
# What the map term adds in time on the same work (mapping issue: at most +30 % on one drone, +15 %
# on ten): tools/benchmarks/bench_map_term.cpp times one solver update (fixed kmax: both variants
# run the same GMRES iterations) and one horizon pass, with the scenario's problem and with the same
# problem less its map term, REPEAT repetitions each; this prints the medians and their ratios.
#   REPEAT=10 tools/bench_map_term.sh
set -euo pipefail
cd "$(dirname "$0")/.."
tools/build.sh >/dev/null
cmake --build build -j"$(nproc)" --target fleetmpc_bench_map_term >/dev/null
echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), $(uname -r)"
out=$(mktemp)
./build/tools/benchmarks/fleetmpc_bench_map_term --benchmark_repetitions="${REPEAT:-10}" \
  --benchmark_report_aggregates_only=true --benchmark_format=json > "$out" 2>/dev/null
/usr/bin/python3 - "$out" <<'PY'
import json, sys
runs = json.load(open(sys.argv[1]))["benchmarks"]
med = {r["run_name"]: r for r in runs if r.get("aggregate_name") == "median"}
print(f"{'measure':<14} {'scenario':<22} {'with map':>10} {'without':>10} {'ratio':>7}  GMRES it.")
for kind in ("solverUpdate", "horizonPass"):
    for sc in ("paper_avoidance_map", "factory_map"):
        a, b = med[f"{kind}/{sc}_with_map"], med[f"{kind}/{sc}_without"]
        unit = a["time_unit"]
        it = f'{a.get("gmres_iterations", 0):.0f} / {b.get("gmres_iterations", 0):.0f}' if kind == "solverUpdate" else ""
        print(f"{kind:<14} {sc:<22} {a['real_time']:>8.3g} {unit} {b['real_time']:>8.3g} {unit} "
              f"{a['real_time'] / b['real_time']:>7.3f}  {it}")
PY
rm -f "$out"
