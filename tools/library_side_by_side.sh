#!/usr/bin/env bash
# fleetmpc side by side with the public C/GMRES library (autogenu-jupyter's
# MultipleShootingCGMRESSolver) at the same settings: the same problem (one drone on the paper's
# square; M drones on `fleetmpc bench --drones M --no-bias`'s antipodal circle, one sigmoid per
# pair: tools/library_side_by_side/ocp_fleet.hpp), the same T, N, zeta, fd step, the same fixed
# kmax (fleetmpc with --gmres-tolerance 0), the same compiler flags (-O3 -march=x86-64-v3, as
# fleetmpc's build on x86-64-v3 machines). Alternating runs; medians of run medians and their ratio
# (tools/side_by_side.py, baseline the library), then instructions per update (callgrind, inside
# the update only).
# Usage: tools/library_side_by_side.sh LIBRARY_DIR [RUNS (default 5)]
# LIBRARY_DIR: a checkout of github.com/ohtsukalab/autogenu-jupyter (header-only; not a Debian
# package, so neither vendored nor built by fleetmpc's CMake). CASES overrides the cases, e.g.
# CASES="1:10 20:6".
set -euo pipefail
cd "$(dirname "$0")/.."
lib=${1:?usage: tools/library_side_by_side.sh LIBRARY_DIR [RUNS]}
runs=${2:-5}
if [[ ! -f "$lib/include/cgmres/multiple_shooting_cgmres_solver.hpp" ]]; then
  echo "library_side_by_side: $lib is not a checkout of autogenu-jupyter (no" \
    "include/cgmres/multiple_shooting_cgmres_solver.hpp)" >&2
  exit 2
fi
cli=$(tools/ensure_built.sh build)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# The library includes Eigen from a git submodule; without it, Debian's Eigen in its place.
mkdir -p "$work/inc/cgmres/thirdparty"
if [[ ! -f "$lib/include/cgmres/thirdparty/eigen/Eigen/Core" ]]; then
  ln -s /usr/include/eigen3 "$work/inc/cgmres/thirdparty/eigen"
fi
echo "[side by side] building the library's harness (-O3 -march=x86-64-v3)" >&2
g++ -std=c++17 -O3 -march=x86-64-v3 -DNDEBUG -I"$lib/include" -I"$work/inc" \
  tools/library_side_by_side/bench_library.cpp -o "$work/bench_library" 2> "$work/build.log" || {
  cat "$work/build.log" >&2
  exit 1
}
cases=${CASES:-"1:10 10:10 20:10 10:6 20:6"}
fleetmpc_args() {  # M KMAX UPDATES
  if [[ $1 == 1 ]]; then
    echo "config/paper_square.yaml --gmres-tolerance 0 --kmax $2 --updates $3"
  else
    echo "--drones $1 --no-bias --gmres-tolerance 0 --kmax $2 --updates $3"
  fi
}
updates_of() { [[ $1 == 1 ]] && echo 350 || echo 200; }  # the whole square; the circles' 20 s
lines="$work/runs.tsv"
: > "$lines"
echo "[side by side] $runs alternating runs of: $cases (load $(cut -d' ' -f1-3 /proc/loadavg))" >&2
for ((r = 1; r <= runs; ++r)); do
  for c in $cases; do
    m=${c%%:*} k=${c##*:} n=$(updates_of "${c%%:*}")
    printf 'M=%s kmax %s\tlibrary\t%s\n' "$m" "$k" "$("$work/bench_library" "$m" "$k" "$n")" >> "$lines"
    # shellcheck disable=SC2046  # one word per argument
    printf 'M=%s kmax %s\tfleetmpc\t%s\n' "$m" "$k" \
      "$("$cli" bench $(fleetmpc_args "$m" "$k" "$n") --json 2>/dev/null)" >> "$lines"
  done
  echo "[side by side] run $r of $runs done" >&2
done
/usr/bin/python3 tools/side_by_side.py "$lines" --baseline library
echo "(load after: $(cut -d' ' -f1-3 /proc/loadavg); $(nproc) CPUs, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'))"
echo
echo "instructions per update (callgrind, inside the update):"
for c in $cases; do
  m=${c%%:*} k=${c##*:} n=$(updates_of "${c%%:*}")
  valgrind --tool=callgrind --collect-atstart=no --callgrind-out-file="$work/cg.lib" \
    "$work/bench_library" "$m" "$k" "$n" > /dev/null 2>&1
  lib_ir=$(callgrind_annotate "$work/cg.lib" 2>/dev/null | awk '/PROGRAM TOTALS/ {gsub(",", "", $1); print $1}')
  if [[ $m == 1 ]]; then
    own=$(BENCH_ARGS="--gmres-tolerance 0 --kmax $k" tools/callgrind_update.sh paper_square)
  else
    own=$(BENCH_ARGS="--no-bias --gmres-tolerance 0 --kmax $k" tools/callgrind_update.sh "circle$m")
  fi
  own_ir=${own##* = }
  own_ir=${own_ir%% per update}
  /usr/bin/python3 -c "
lib, own = $lib_ir / $n, $own_ir
note = '' if '$m' == '1' else ' (its runs with pruning on and off together)'
print('M=%s kmax %s: library %.1f k, fleetmpc %.1f k%s, ratio %.2f' % ('$m', '$k', lib / 1e3, own / 1e3, note, own / lib))"
done
