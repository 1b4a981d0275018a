#!/usr/bin/env bash
# The DDS service on loopback: starts the simulator (4 AR.Drones), the fleet manager and the swap
# mission in the background, shows `fleetmpc status` while they fly, and stops everything it
# started (also on Ctrl-C). Build first (tools/build.sh); FLEETMPC=path overrides the binary.
#   tools/demo-dds.sh [--secure] [seconds, default 15]
# --secure: the same flight under DDS Security: certificates made by tools/make-certs.sh in the
# log folder, a copy of the fleet configuration with `service: security: {folder: ...}`, and every
# process with the identity of its role (serve: manager, sim: sim, the clients: client-operator).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cli="${FLEETMPC:-$root/build/src/fleetmpc}"
secure=0
if [[ "${1:-}" == "--secure" ]]; then
  secure=1
  shift
fi
secs="${1:-15}"
fleet="$root/config/fleet_swap4.yaml"
domain=199
export CYCLONEDDS_URI="file://$root/config/cyclonedds-loopback.xml"
logs="$(mktemp -d)"
config=()
if [[ $secure -eq 1 ]]; then
  "$root/tools/make-certs.sh" "$logs/certs" --drones 1,2,3,4 --clients operator >"$logs/certs.log"
  sed "s|^service:|service:\n  security: {folder: $logs/certs}|" "$fleet" >"$logs/fleet_swap4_secure.yaml"
  fleet="$logs/fleet_swap4_secure.yaml"
  config=(--config "$fleet")
  echo "[demo] DDS Security on: certificates in $logs/certs"
fi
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
"$cli" mission "$root/config/missions/swap4.yaml" "${config[@]}" --domain $domain --duration "$secs" >"$logs/mission.log" 2>&1 &
pids+=($!)
"$cli" status "${config[@]}" --domain $domain --refresh 0.5 --duration "$secs"
