#!/usr/bin/env bash
# The DDS service on loopback: starts the simulator (4 AR.Drones), the fleet manager and the swap
# mission in the background, shows `fleetmpc status` while they fly, and stops everything it
# started (also on Ctrl-C). Build first (tools/build.sh); FLEETMPC=path overrides the binary.
#   tools/demo-dds.sh [seconds, default 15]
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cli="${FLEETMPC:-$root/build/src/fleetmpc}"
secs="${1:-15}"
fleet="$root/config/fleet_swap4.yaml"
domain=199
export CYCLONEDDS_URI="file://$root/config/cyclonedds-loopback.xml"
logs="$(mktemp -d)"
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
  for p in "${pids[@]}"; do wait "$p" 2>/dev/null || true; done
  echo "[demo] stopped; logs in $logs"
}
trap cleanup EXIT INT TERM
"$cli" serve --config "$fleet" --domain $domain --duration $((secs + 5)) >"$logs/serve.log" 2>&1 &
pids+=($!)
"$cli" sim --config "$fleet" --domain $domain --duration $((secs + 5)) >"$logs/sim.log" 2>&1 &
pids+=($!)
sleep 1
"$cli" mission "$root/config/missions/swap4.yaml" --domain $domain --duration "$secs" >"$logs/mission.log" 2>&1 &
pids+=($!)
"$cli" status --domain $domain --refresh 0.5 --duration "$secs"
