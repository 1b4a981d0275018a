#!/usr/bin/env bash
# Builds the libFuzzer targets (clang, -fsanitize=fuzzer,address,undefined; FLEETMPC_FUZZ=ON) into
# build-fuzz/ and runs each for N seconds on its seed corpus test/fuzz/corpus/<target>/. New
# corpus entries go to a temporary folder (printed; the seed corpus is not changed: copy what is
# worth keeping). Exits non-zero when a target crashes, leaks, trips UBSan or times out, and
# prints the input that did it (reproduce: build-fuzz/test/fuzz/<target> <file>).
#
#   tools/fuzz.sh [--seconds N] [target...]     targets: fuzz_scenario fuzz_fleet_config fuzz_map
#                                               fuzz_map_spec fuzz_sample_validation (default: all)
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=300
targets=()
while [ $# -gt 0 ]; do
  case "$1" in
    --seconds) seconds="$2"; shift 2 ;;
    --seconds=*) seconds="${1#--seconds=}"; shift ;;
    -h|--help) sed -n '2,10p' "$0"; exit 0 ;;
    *) targets+=("$1"); shift ;;
  esac
done
all=(fuzz_scenario fuzz_fleet_config fuzz_map fuzz_map_spec fuzz_sample_validation)
[ ${#targets[@]} -gt 0 ] || targets=("${all[@]}")

echo "[fuzz] building build-fuzz/ (clang, libFuzzer + ASan + UBSan)"
launcher=()
command -v ccache > /dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
cmake -S . -B build-fuzz -DCMAKE_BUILD_TYPE=Release -DCMAKE_C_COMPILER=clang \
  -DCMAKE_CXX_COMPILER=clang++ -DFLEETMPC_FUZZ=ON -DFLEETMPC_BUILD_TESTS=OFF \
  -DFLEETMPC_BUILD_BENCHMARKS=OFF "${launcher[@]}" > /dev/null
cmake --build build-fuzz -j"$(nproc)" --target "${targets[@]}" > /dev/null

work=$(mktemp -d "${TMPDIR:-/tmp}/fleetmpc_fuzz.XXXXXX")
export TMPDIR="$work"  # the map targets' scratch files
failed=()
for t in "${targets[@]}"; do
  corpus="test/fuzz/corpus/$t"
  [ -d "$corpus" ] || { echo "[fuzz] $t: no seed corpus $corpus" >&2; exit 2; }
  mkdir -p "$work/$t/new" "$work/$t/artifacts"
  echo "[fuzz] $t: ${seconds} s on $(ls "$corpus" | wc -l) seeds"
  rc=0
  ASAN_OPTIONS=detect_leaks=1:abort_on_error=0 UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 \
    "build-fuzz/test/fuzz/$t" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 \
    -print_final_stats=1 -artifact_prefix="$work/$t/artifacts/" "$work/$t/new" "$corpus" \
    > "$work/$t/log.txt" 2>&1 || rc=$?
  execs=$(grep -m1 '^stat::number_of_executed_units' "$work/$t/log.txt" | awk '{print $2}')
  rate=$(grep -m1 '^stat::average_exec_per_sec' "$work/$t/log.txt" | awk '{print $2}')
  cov=$(grep -E '^#[0-9]+' "$work/$t/log.txt" | tail -1 | grep -o 'cov: [0-9]*' || true)
  echo "[fuzz] $t: exit $rc, ${execs:-?} runs, ${rate:-?} execs/s, ${cov:-cov: ?}," \
    "$(ls "$work/$t/new" | wc -l) new corpus entries in $work/$t/new"
  if [ "$rc" -ne 0 ]; then
    failed+=("$t")
    grep -m3 -E 'ERROR: |runtime error|SUMMARY' "$work/$t/log.txt" >&2 || true
    for a in "$work/$t"/artifacts/*; do
      [ -e "$a" ] && echo "[fuzz] $t: the input: $a (log: $work/$t/log.txt)" >&2
    done
  fi
done
if [ ${#failed[@]} -gt 0 ]; then
  echo "[fuzz] FAILED: ${failed[*]}" >&2
  exit 1
fi
echo "[fuzz] no crash in ${targets[*]}"
