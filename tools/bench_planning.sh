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
source tools/real_map_configs.sh
for m in "${maps[@]}"; do
  printf '%-32s ' "$m"
  "$cli" map goals "$m" --pairs "$pairs" --seed "$seed" --plan-only | grep '^refused'
done
printf '%-32s ' "config/map_factory16.yaml --fleet"
"$cli" map goals config/map_factory16.yaml --fleet --pairs "$rounds" --seed "$seed" | grep '^fleet:'
