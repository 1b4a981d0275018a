#!/usr/bin/env bash
# Instructions per solver update (callgrind counts instructions: repeatable where time is noisy).
# Usage: tools/callgrind_update.sh [SCENARIO ...]   (default: paper_square paper_avoidance_moving)
# Counts only inside CmscgmresSolver::update over the scenario's updates, divided by their number.
# BENCH_ARGS is passed to `fleetmpc bench` (e.g. BENCH_ARGS=--no-map: the same scenario without
# its map term).
set -euo pipefail
cd "$(dirname "$0")/.."
tools/build.sh >/dev/null
fn='fleetmpc::CmscgmresSolver::update(double, Eigen::Ref<Eigen::Matrix<double, -1, 1, 0, -1, 1> const, 0, Eigen::InnerStride<1> >)'
for s in "${@:-paper_square paper_avoidance_moving}"; do
  for name in $s; do
    out=$(mktemp)
    updates=$(./build/src/fleetmpc bench "config/$name.yaml" ${BENCH_ARGS:-} --json | /usr/bin/python3 -c 'import json,sys; print(json.load(sys.stdin)["updates"])')
    valgrind --tool=callgrind --callgrind-out-file="$out" --toggle-collect="$fn" \
      ./build/src/fleetmpc bench "config/$name.yaml" ${BENCH_ARGS:-} >/dev/null 2>&1
    total=$(callgrind_annotate "$out" 2>/dev/null | awk '/PROGRAM TOTALS/ {gsub(",", "", $1); print $1}')
    rm -f "$out"
    echo "$name${BENCH_ARGS:+ ($BENCH_ARGS)}: $total instructions in $updates updates = $((total / updates)) per update"
  done
done
