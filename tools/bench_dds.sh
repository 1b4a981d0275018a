#!/usr/bin/env bash
# Latency over DDS on loopback, from a state sample written to the command for that drone
# received (the solve included): p50/p99 for 1 and 10 drones at 10 Hz and 50 Hz control.
# The simulator runs lock-step paced by the wall clock (a set of states every period) and the
# manager updates as soon as a drone set's states are in, so the figure is transport + take +
# solve + write + transport, not the wait for a periodic tick.
#   tools/bench_dds.sh [seconds per case, default 10]      (FLEETMPC=path/to/fleetmpc to override)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cli="${FLEETMPC:-$root/build/src/fleetmpc}"
secs="${1:-10}"
export CYCLONEDDS_URI="file://$root/config/cyclonedds-loopback.xml"
domain=201
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; wait 2>/dev/null || true; }
trap cleanup EXIT
printf "%-8s %-8s %10s %10s %10s %12s\n" drones rate "p50 [us]" "p99 [us]" "max [us]" "solve p50"
for case in "1 fleet_paper_square paper_square" "10 fleet_circle10 circle10"; do
  read -r n fleet mission <<<"$case"
  for hz in 10 50; do
    period=$(python3 -c "print(1.0/$hz)")
    domain=$((domain + 1))
    log=$(mktemp)
    "$cli" serve --config "$root/config/$fleet.yaml" --domain $domain --lockstep --period "$period" \
      --quiet --duration $((secs + 30)) >"$log" 2>&1 &
    pids+=($!)
    "$cli" mission "$root/config/missions/$mission.yaml" --domain $domain --t0 0 --quiet \
      --duration $((secs + 30)) >/dev/null 2>&1 &
    pids+=($!)
    sleep 1
    line=$("$cli" sim --config "$root/config/$fleet.yaml" --domain $domain --lockstep --paced \
      --period "$period" --duration "$secs")
    kill "${pids[-2]}" "${pids[-1]}" 2>/dev/null || true
    wait "${pids[-2]}" 2>/dev/null || true
    solve=$(sed -n 's/.*solve us p50 \([0-9.]*\).*/\1/p' "$log")
    rm -f "$log"
    p50=$(sed -n 's/.*p50 \([0-9.]*\) p99.*/\1/p' <<<"$line")
    p99=$(sed -n 's/.*p99 \([0-9.]*\) max.*/\1/p' <<<"$line")
    max=$(sed -n 's/.*max \([0-9.]*\) (.*/\1/p' <<<"$line")
    printf "%-8s %-8s %10s %10s %10s %12s\n" "$n" "${hz} Hz" "$p50" "$p99" "$max" "$solve"
  done
done
echo "CPU: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), $(nproc) cores"
