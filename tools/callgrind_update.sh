#!/usr/bin/env bash
# Instructions per solver update (callgrind counts instructions: repeatable where time is noisy).
# Usage: tools/callgrind_update.sh [SCENARIO | circleM ...]   (default: paper_square
# paper_avoidance_moving; circleM: the antipodal circle of M drones of `fleetmpc bench --drones M`)
# Counts only inside CmscgmresSolver::update over the scenario's updates, divided by their number.
# BENCH_ARGS is passed to `fleetmpc bench` (e.g. BENCH_ARGS=--no-map: the same scenario without
# its map term).
set -euo pipefail
cd "$(dirname "$0")/.."
# BUILD: another configured build directory to measure (tools/ensure_built.sh).
cli=$(tools/ensure_built.sh "${BUILD:-build}")
fn='fleetmpc::CmscgmresSolver::update(double, Eigen::Ref<Eigen::Matrix<double, -1, 1, 0, -1, 1> const, 0, Eigen::InnerStride<1> >)'
# The fleet controller calls the overload with the state rate given.
fn3='fleetmpc::CmscgmresSolver::update(double, Eigen::Ref<Eigen::Matrix<double, -1, 1, 0, -1, 1> const, 0, Eigen::InnerStride<1> >, Eigen::Ref<Eigen::Matrix<double, -1, 1, 0, -1, 1> const, 0, Eigen::InnerStride<1> >)'
for s in "${@:-paper_square paper_avoidance_moving}"; do
  for name in $s; do
    out=$(mktemp)
    if [[ "$name" =~ ^circle([0-9]+)$ ]]; then  # circleM: `bench --drones M` (pruning on and off)
      args=(--drones "${BASH_REMATCH[1]}")
      toggle=$fn3
    else
      args=("config/$name.yaml")
      toggle=$fn
    fi
    updates=$("$cli" bench "${args[@]}" ${BENCH_ARGS:-} --json 2>/dev/null | /usr/bin/python3 -c '
import json, sys
j = json.load(sys.stdin)
print(sum(r["updates"] for r in j["runs"]) if "runs" in j else j["updates"])')
    valgrind --tool=callgrind --callgrind-out-file="$out" --toggle-collect="$toggle" \
      "$cli" bench "${args[@]}" ${BENCH_ARGS:-} >/dev/null 2>&1
    total=$(callgrind_annotate "$out" 2>/dev/null | awk '/PROGRAM TOTALS/ {gsub(",", "", $1); print $1}')
    rm -f "$out"
    echo "$name${BENCH_ARGS:+ ($BENCH_ARGS)}: $total instructions in $updates updates = $((total / updates)) per update"
  done
done
