#!/usr/bin/env bash
# Planning time per target on the real maps (issue 18): PAIRS seeded random start/goal pairs,
# planned only (`fleetmpc map goals --plan-only`), median / p99 / max of the planner's time. The
# acceptance figure: geb079 p99 <= 50 ms. Then the factory fleet (config/map_factory16.yaml):
# ROUNDS rounds of its 16 drones flown at once to random goals (`fleetmpc map goals --fleet`):
# success rate, time to goal against path length / max speed, planning time (median, p99), min
# map distance, time inside occupied voxels, min pair separation.
# Usage: tools/bench_planning.sh [PAIRS] [SEED] [ROUNDS]
set -euo pipefail
cd "$(dirname "$0")/.."
pairs="${1:-200}"
seed="${2:-1}"
rounds="${3:-10}"
cli=$(tools/ensure_built.sh "${BUILD:-build}")
maps=(config/map_geb079.yaml config/factory_map.yaml config/map_power_plant.yaml)
# fr_078's licence is not stated: the map is read from ../shared/maps where it exists (never
# copied here), through a copy of docs/examples/map_fr078.yaml that names it.
if [ -f ../shared/maps/fr_078_tidyup.bt ]; then
  fr=$(mktemp --suffix=.yaml)
  trap 'rm -f "$fr"' EXIT
  sed "s#file: fr_078_tidyup.bt#file: $(cd ../shared/maps && pwd)/fr_078_tidyup.bt#" \
    docs/examples/map_fr078.yaml > "$fr"
  maps+=("$fr")
fi
for m in "${maps[@]}"; do
  printf '%-32s ' "$m"
  "$cli" map goals "$m" --pairs "$pairs" --seed "$seed" --plan-only | grep '^refused'
done
printf '%-32s ' "config/map_factory16.yaml --fleet"
"$cli" map goals config/map_factory16.yaml --fleet --pairs "$rounds" --seed "$seed" | grep '^fleet:'
