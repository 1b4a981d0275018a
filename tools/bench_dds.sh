#!/usr/bin/env bash
# Latency over DDS on loopback, from a state sample written to the command for that drone
# received (the solve included): p50/p99 for 1 and 10 drones at 10 Hz and 50 Hz control.
# The simulator runs lock-step paced by the wall clock (a set of states every period) and the
# manager updates as soon as a drone set's states are in, so the figure is transport + take +
# solve + write + transport, not the wait for a periodic tick.
#   tools/bench_dds.sh [--rt] [rounds per case, default 600]    (FLEETMPC=path/to/fleetmpc)
# A case runs the same number of rounds (control periods) at every rate: 600 rounds are 60 s at
# 10 Hz and 12 s at 50 Hz. Samples within a round are correlated (one stall delays all its
# drones), so the p99 is about the 1% worst rounds: with 100 rounds it would be the 1-2 worst.
# --rt: sim and serve (all their threads, Cyclone's included) run SCHED_FIFO priority 20, both on
# the last CPU (their --rt-priority 20 --cpu N; needs root or CAP_SYS_NICE). Without it: default
# scheduling.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cli="${FLEETMPC:-$root/build/src/fleetmpc}"
rt=()
if [[ "${1:-}" == "--rt" ]]; then
  cpu=$(($(nproc) - 1))
  rt=(--rt-priority 20 --cpu "$cpu")
  if ! chrt -f 20 true 2>/dev/null; then
    echo "bench_dds.sh --rt: cannot set SCHED_FIFO (needs root or CAP_SYS_NICE)" >&2
    exit 1
  fi
  shift
fi
rounds="${1:-600}"
export CYCLONEDDS_URI="file://$root/config/cyclonedds-loopback.xml"
domain=201
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
  wait 2>/dev/null || true
}
trap cleanup EXIT
echo "scheduling: ${rt[*]:-default}; $rounds rounds per case"
printf "%-8s %-8s %10s %10s %10s %9s %12s\n" drones rate "p50 [us]" "p99 [us]" "max [us]" samples \
  "solve p50"
for case in "1 fleet_paper_square paper_square" "10 fleet_circle10 circle10"; do
  read -r n fleet mission <<<"$case"
  for hz in 10 50; do
    period=$(python3 -c "print(1.0/$hz)")
    secs=$(python3 -c "print($rounds/$hz)")
    wall=$(python3 -c "print(int($rounds/$hz) + 30)")
    domain=$((domain + 1))
    log=$(mktemp)
    "$cli" serve --config "$root/config/$fleet.yaml" --domain $domain --lockstep \
      --period "$period" --quiet --duration "$wall" "${rt[@]}" >"$log" 2>&1 &
    pids+=($!)
    "$cli" mission "$root/config/missions/$mission.yaml" --domain $domain --t0 0 --quiet \
      --duration "$wall" >/dev/null 2>&1 &
    pids+=($!)
    sleep 1
    line=$("$cli" sim --config "$root/config/$fleet.yaml" --domain $domain --lockstep \
      --paced --period "$period" --duration "$secs" "${rt[@]}")
    kill "${pids[-2]}" "${pids[-1]}" 2>/dev/null || true
    wait "${pids[-2]}" 2>/dev/null || true
    solve=$(sed -n 's/.*solve us p50 \([0-9.]*\).*/\1/p' "$log")
    rm -f "$log"
    p50=$(sed -n 's/.*p50 \([0-9.]*\) p99.*/\1/p' <<<"$line")
    p99=$(sed -n 's/.*p99 \([0-9.]*\) max.*/\1/p' <<<"$line")
    max=$(sed -n 's/.*max \([0-9.]*\) (.*/\1/p' <<<"$line")
    samples=$(sed -n 's/.*(\([0-9]*\) samples).*/\1/p' <<<"$line")
    printf "%-8s %-8s %10s %10s %10s %9s %12s\n" "$n" "${hz} Hz" "$p50" "$p99" "$max" "$samples" \
      "$solve"
  done
done
echo "CPU: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), $(nproc) cores"
