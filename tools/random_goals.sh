#!/usr/bin/env bash
# Random start/goal pairs in the real maps (issue 18): for each map scenario, PAIRS seeded pairs
# drawn in free space, unconnected goals refused, the others flown by one drone on its global path
# (`fleetmpc map goals`). Prints each map's table and a summary line; exits 1 if a connected pair
# did not arrive or entered an occupied voxel. Usage: tools/random_goals.sh [PAIRS] [SEED] [ARGS...]
# (ARGS go to every `fleetmpc map goals`, e.g. --any-start). Then the fleets in maps: PAIRS / 5
# rounds of the factory's 16 drones to random goals (`--fleet`) and the geb079 swap of 8. The
# short versions run in CI as MapRandomGoals.ShortVersionEveryConnectedPairArrivesClear and
# MapFleet.*.
set -euo pipefail
cd "$(dirname "$0")/.."
pairs="${1:-50}"
seed="${2:-1}"
shift $(( $# > 2 ? 2 : $# ))
cli=$(tools/ensure_built.sh "${BUILD:-build}")
source tools/real_map_configs.sh
status=0
for m in "${maps[@]}"; do
  echo "== $m"
  "$cli" map goals "$m" --pairs "$pairs" --seed "$seed" "$@" || status=1
done
echo "== config/map_factory16.yaml --fleet"
"$cli" map goals config/map_factory16.yaml --fleet --pairs $(( pairs / 5 > 0 ? pairs / 5 : 1 )) \
  --seed "$seed" || status=1
echo "== config/map_geb079_swap8.yaml"
out=$(mktemp -d)
"$cli" run config/map_geb079_swap8.yaml --out "$out" --force --no-plots --quiet || status=1
rm -rf "$out"
exit $status
