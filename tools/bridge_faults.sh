#!/usr/bin/env bash
# The bridges' watchdog figures (docs/driver-guide.md, README): each reaction measured over N
# trials (default 100) on loopback with the fake AR.Drone of test/fake_ardrone.hpp, printed as
# median and max:
#   command silence -> hover  (the bridge's watchdog, service.watchdog 0.25 s; test
#                              BridgeE2E.CommandSilenceHovers): last command written -> first
#                              PCMD flag 0 at the drone
#   command silence -> land   (--land-after 1 s; BridgeE2E.CommandSilenceLands, a new drone and
#                              bridge per trial): last command written -> first AT*REF land
#   mocap loss -> hover       (stale_after 0.3 s + the manager's update + the bridge;
#                              BridgeE2E.MocapLossHovers): last pose -> first PCMD flag 0
#   tools/bridge_faults.sh [--trials N]      BUILD=dir: another build directory
# About 1 s per hover trial, 3.5 s per land trial, 1 s per mocap trial: ~9 minutes for 100.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="${BUILD:-build}"
trials=100
while [[ $# -gt 0 ]]; do
  case "$1" in
    --trials) trials="$2"; shift 2 ;;
    -h|--help) sed -n '2,14p' "$0"; exit 0 ;;
    *) echo "bridge_faults.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
[[ "$trials" =~ ^[1-9][0-9]*$ ]] || { echo "bridge_faults.sh: --trials: '$trials' is not a positive integer" >&2; exit 2; }
exe="$root/$build/test/fleetmpc_bridge_e2e_tests"
[[ -x "$exe" ]] || { echo "bridge_faults.sh: $exe not built (cmake --build $build --target fleetmpc fleetmpc_bridge_e2e_tests)" >&2; exit 2; }
export CYCLONEDDS_URI="file://$root/config/cyclonedds-loopback.xml"
log="$(mktemp)"
trap 'rm -f "$log"' EXIT
rc=0
FLEETMPC_BRIDGE_TRIALS="$trials" "$exe" \
  --gtest_filter='BridgeE2E.CommandSilenceHovers:BridgeE2E.CommandSilenceLands:BridgeE2E.MocapLossHovers' \
  >"$log" 2>&1 || rc=1
echo "| reaction | trials | median | max |"
echo "| --- | --- | --- | --- |"
grep -E ' trials, min ' "$log" | sed -E 's/^(.*): ([0-9]+) trials, min ([0-9.]+) s, median ([0-9.]+) s, max ([0-9.]+) s$/| \1 | \2 | \4 s | \5 s |/'
echo "($(nproc) CPUs: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//'))"
if [[ $rc -ne 0 ]]; then
  grep -E 'Failure' -A3 "$log" >&2
  echo "bridge_faults.sh: a trial was outside its bound (above)" >&2
fi
exit $rc
