#!/usr/bin/env bash
# The restart of the target-loss safety issue, repeated: a simulated drone (fleet_paper_square),
# `fleetmpc target` sets a new target and exits 0 once the manager confirmed it, the manager is
# killed (SIGKILL) right after, and a new manager on the same journal must have that target as
# the drone's reference within 3 s. Prints lost/total (and unconfirmed targets, which are not
# losses: `target` said so). Exit 0 when nothing was lost. Build first (tools/build.sh);
# FLEETMPC=path overrides the binary.
#   tools/restart_loss.sh [restarts, default 10] [domain, default 198]
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cli="${FLEETMPC:-$root/build/src/fleetmpc}"
runs="${1:-10}"
domain="${2:-198}"
fleet="$root/config/fleet_paper_square.yaml"
export CYCLONEDDS_URI="file://$root/config/cyclonedds-loopback.xml"
logs="$(mktemp -d)"
journal="$logs/manager.journal"
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
  for p in "${pids[@]}"; do wait "$p" 2>/dev/null || true; done
}
trap cleanup EXIT INT TERM

start_serve() {  # $1: log name; sets serve_pid
  "$cli" serve --config "$fleet" --domain "$domain" --journal "$journal" --duration 600 \
    >"$logs/$1.log" 2>&1 &
  serve_pid=$!
  pids+=("$serve_pid")
}
# The reference of drone 0 in the next status, as `status` prints it: "ref (  x,   y,   z)".
ref_of_drone0() {
  "$cli" status --domain "$domain" --once --wait 1 2>/dev/null |
    grep -E '^  drone +0 ' | grep -oE 'ref \([^)]*\)' || true
}

"$cli" sim --config "$fleet" --domain "$domain" --duration 600 >"$logs/sim.log" 2>&1 &
pids+=($!)
start_serve serve0
for _ in $(seq 50); do
  [ -n "$(ref_of_drone0)" ] && break
  sleep 0.2
done

xs=(-1.00 -0.50 0.00)
ys=(1.00 0.50)
lost=0 confirmed=0 unconfirmed=0
for i in $(seq "$runs"); do
  # Targets on a small square around the start, a different one each time.
  x=${xs[$((i % 3))]} y=${ys[$((i % 2))]} z=1.20
  ok=1
  if ! "$cli" target --domain "$domain" --drone 0 --pos "$x,$y,$z" >"$logs/target$i.log" 2>&1; then
    ok=0
    unconfirmed=$((unconfirmed + 1))
    echo "[restart $i] target ($x, $y, $z) not confirmed: $(tail -1 "$logs/target$i.log")"
  fi
  kill -9 "$serve_pid"
  wait "$serve_pid" 2>/dev/null || true
  start_serve "serve$i"
  [ "$ok" -eq 1 ] || continue
  confirmed=$((confirmed + 1))
  want=$(printf 'ref (%6.2f, %6.2f, %6.2f)' "$x" "$y" "$z")
  got=""
  end=$(($(date +%s%N) + 3000000000))
  while [ "$(date +%s%N)" -lt "$end" ]; do
    got="$(ref_of_drone0)"
    [ "$got" = "$want" ] && break
    sleep 0.1
  done
  if [ "$got" = "$want" ]; then
    echo "[restart $i] kept: $want"
  else
    lost=$((lost + 1))
    echo "[restart $i] LOST: wanted $want, got '${got:-no status}' (logs: $logs/serve$i.log)"
  fi
done
echo "restart_loss: lost $lost/$confirmed confirmed targets ($unconfirmed of $runs not confirmed);" \
  "logs in $logs"
[ "$lost" -eq 0 ] && [ "$unconfirmed" -eq 0 ]
