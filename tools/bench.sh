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
    for tol in scenario 0; do
      args=()
      [[ $tol == scenario ]] || args=(--gmres-tolerance "$tol")
      j=$("$cli" bench "config/$s.yaml" --updates "$updates" "${args[@]}" --json)
      printf '%s\t%s\n' "$tol" "$j" >> "$out"
    done
  done
done
/usr/bin/python3 - "$out" <<'PY'
import collections, json, statistics, sys
rows = collections.OrderedDict()
for line in open(sys.argv[1]):
    mode, j = line.rstrip("\n").split("\t", 1)
    r = json.loads(j)
    rows.setdefault(r["scenario"], {}).setdefault(mode, []).append(r)
print("%-24s %-22s %9s %9s %9s %6s   ratio" % ("scenario", "GMRES", "median", "p99", "max", "iters"))
for name, modes in rows.items():
    med = {}
    for mode in ("scenario", "0"):
        rs = modes[mode]
        med[mode] = statistics.median(r["solve_us"]["median"] for r in rs)
        p99 = statistics.median(r["solve_us"]["p99"] for r in rs)
        mx = max(r["solve_us"]["max"] for r in rs)
        it = statistics.median(r["gmres_iterations"]["median"] for r in rs)
        label = "tolerance %g" % rs[0]["gmres_tolerance"] if mode == "scenario" else "kmax (tolerance 0)"
        print("%-24s %-22s %6.2f us %6.2f us %6.1f us %6.0f" % (name, label, med[mode], p99, mx, it),
              end="")
        print("   %.2f" % (med["scenario"] / med["0"]) if mode == "0" else "")
print("(%d runs of each over the scenario's length, alternating)" % len(rs))
PY
rm -f "$out"
