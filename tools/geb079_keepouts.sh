#!/usr/bin/env bash
# Which keep-outs an AR.Drone-size fleet can use in geb079's corridor (issue 18, item 3): swaps of
# 2 and 4 drones on the corridor's clear stretch and 2 drones through its door (x = 2 m), at one
# height (1.2 m), for pair keep-outs (pair_avoidance.d, a = 3 / d^2 as the shipped fleets) and map
# keep-outs (map.sigmoid.d) around an AR.Drone 2.0's span (radius 0.26 m: docs/safety.md; the
# loader refuses a map keep-out below 0.26 + map.plan_check_tolerance 0.05 = 0.31 m).
# Prints one line per run: arrivals, closest pair, smallest map distance. Usage:
#   tools/geb079_keepouts.sh [BUILD_DIR]     (default build)
set -euo pipefail
cd "$(dirname "$0")/.."
cli="${1:-build}/src/fleetmpc"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
map="$PWD/test/data/maps/geb079.bt"
for layout in swap2 swap4 door2; do
  for pd in 0.55 0.6 0.7 0.8; do
    for md in 0.35 0.4; do
      f="$tmp/$layout-$pd-$md.yaml"
      python3 - "$layout" "$pd" "$md" "$map" >"$f" <<'PY'
import sys
layout, pd, md, path = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
pairs = {"swap2": [(-4.5, 0.5)], "swap4": [(-4.5, 0.5), (-2.0, -0.5)], "door2": [(-0.5, 4.5)]}
print(f"""name: {layout}
duration: 40
solver: {{horizon: 1.0, stages: 10, fd_step: 0.001, kmax: 10, zeta: 10.0, sampling_period: 0.1}}
pair_avoidance: {{a: {round(3 / pd**2, 2)}, b: 30, d: {pd}, lateral_bias: 2, approach_distance: 1.5,
                 pruning: true, pruning_slack: 0.5}}
map: {{file: {path}, unknown: free, volume: [-7, -2, -0.3, 12, 2, 2.8], max_distance: 3.0,
      sigmoid: {{a: 20.0, b: 30.0, d: {md}}}}}
drones:""")
i = 0
for a, b in pairs[layout]:
    for s, g in ((a, b), (b, a)):
        print(f"  - {{id: {i}, radius: 0.26, initial_state: [{s}, 0, 1.2, 0, 0, 0], "
              f"targets: [{{t: 0, state: [{g}, 0, 1.2, 0, 0, 0]}}]}}")
        i += 1
PY
      out=$("$cli" run "$f" --out "$tmp/out" --force --no-plots --quiet --allow-fail 2>&1 || true)
      fleet=$(grep -o 'fleet: [0-9]* drones, [0-9]* arrived[^;]*; min separation [0-9.]* m' <<<"$out" || true)
      minmap=$(grep -o 'min map distance [0-9.]*' <<<"$out" | awk '{print $4}' | sort -n | head -1)
      refused=$(grep -o 'configuration error: .*' <<<"$out" | head -1 || true)
      echo "$layout pair $pd map $md: ${fleet:-$refused} | min map ${minmap:--} m"
    done
  done
done
