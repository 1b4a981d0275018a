#!/usr/bin/env bash
# How many GMRES iterations the fleets need (fleet issue: "keep the closed loop good as M grows;
# measure and choose, and report residual against M"): every arena scenario in full, closed loop
# on the embedded simulator, at each kmax (`fleetmpc run --kmax`), one row per arena and kmax:
# arrivals, minimum separation, residual median / p95 / max and solve median. Release build.
#   KMAX="4 5 6 8 10" tools/bench_fleet_kmax.sh
set -euo pipefail
cd "$(dirname "$0")/.."
cli=$(tools/ensure_built.sh build)
echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), $(uname -r)"
printf '%-16s %6s %4s %8s %9s %10s %10s %10s %10s %10s\n' scenario drones kmax arrived \
  min_sep_m res_median res_p95 res_max solve_med solve_p99
for s in arena_swap4 arena_circle8 arena_circle20 arena_factory16 arena_circle50; do
  for k in ${KMAX:-4 5 6 8 10}; do
    out="out/kmax/$s-k$k"
    "$cli" run "config/$s.yaml" --kmax "$k" --out "$out" --force --no-plots --quiet > /dev/null || test $? -eq 3  # 3: not all arrived
    /usr/bin/python3 - "$out/summary.json" "$k" <<'PY'
import json, sys
j = json.load(open(sys.argv[1]))
d = j["drones"]
r, t = j["residual"], j["solve_us"]
bad = sum(v for k, v in j["status_counts"].items() if k != "ok")
print("%-16s %6d %4s %4d/%-3d %9.3f %10.2e %10.2f %10.2f %8.0f us %7.0f us%s" % (
    j["scenario"], len(d), sys.argv[2], sum(x["arrived"] for x in d), len(d),
    j["min_separation_m"], r["median"], r["p95"], r["max"], t["median"], t["p99"],
    "  (%d updates not ok)" % bad if bad else ""))
PY
  done
done
