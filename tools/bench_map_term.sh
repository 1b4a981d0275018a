#!/usr/bin/env bash
# What the map term adds in time on the same work (mapping issue: at most +30 % on one drone, +15 %
# on ten): tools/benchmarks/bench_map_term.cpp times one solver update (fixed kmax: every variant
# runs the same GMRES iterations) with the map term, with it evaluated anew in the GMRES products
# (solver.linearized_products off) and without it, interleaved update by update; and one horizon
# pass and the term's own pass. REPEAT repetitions each; this prints the medians and ratios.
#   REPEAT=5 tools/bench_map_term.sh
set -euo pipefail
cd "$(dirname "$0")/.."
tools/build.sh >/dev/null
cmake --build build -j"$(nproc)" --target fleetmpc_bench_map_term >/dev/null
echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), $(uname -r)"
out=$(mktemp)
./build/tools/benchmarks/fleetmpc_bench_map_term --benchmark_repetitions="${REPEAT:-5}" \
  --benchmark_format=json > "$out" 2>/dev/null
/usr/bin/python3 - "$out" <<'PY'
import json, statistics, sys
runs = json.load(open(sys.argv[1]))["benchmarks"]
it = [r for r in runs if r.get("run_type") == "iteration"]
med = {r["run_name"]: r for r in runs if r.get("aggregate_name") == "median"}
def m(name, key):
    return statistics.median(r[key] for r in it if r["run_name"] == name)
print("one update, same work (medians over repetitions of per-update medians and ratios):")
print(f"{'scenario':<22} {'with map':>9} {'products anew':>14} {'without':>9} {'ratio':>6} {'anew':>6}  GMRES it.")
for sc in ("paper_avoidance_map", "factory_map"):
    n = f"solverUpdatePaired/{sc}"
    reps = [r for r in it if r["run_name"] == n]
    print(f"{sc:<22} {m(n, 'with_us'):7.3g} us {m(n, 'anew_us'):11.3g} us {m(n, 'without_us'):6.3g} us "
          f"{m(n, 'ratio'):6.3f} {m(n, 'ratio_anew'):6.3f}  {m(n, 'gmres_iterations'):.0f}"
          f"   (ratios {min(r['ratio'] for r in reps):.3f}-{max(r['ratio'] for r in reps):.3f})")
print("one horizon pass (dynamics and Hamiltonian gradient), and the map term's own pass:")
for sc in ("paper_avoidance_map", "factory_map"):
    a, b = med[f"horizonPass/{sc}_with_map"], med[f"horizonPass/{sc}_without"]
    t = med[f"mapTermPass/{sc}"]
    print(f"{sc:<22} {a['real_time']:7.4g} / {b['real_time']:.4g} ns  ratio {a['real_time'] / b['real_time']:.3f}"
          f"   term alone {t['real_time']:.4g} ns over {t['points']:.0f} points")
PY
rm -f "$out"
