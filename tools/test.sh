#!/usr/bin/env bash
# Set-up, Release build and every test through ctest (unit, scenario, map, the DDS end-to-end
# tests, label e2e, the fault suite, label faults, and the DDS Security tests, label security:
# certificates made with openssl by tools/make-certs.sh), the installed package with the examples
# built against it (tools/test_examples.sh: default compiler flags, the ABI check), the core alone
# (build-core: Eigen and GoogleTest, every other package hidden from CMake), then the map
# tests again under AddressSanitizer + UBSan: they parse untrusted files; then 30 s of libFuzzer on
# each loader (tools/fuzz.sh, build-fuzz/). This is the command CI
# runs.
set -euo pipefail
cd "$(dirname "$0")/.."
tools/setup.sh
tools/build.sh
(cd build && ctest --output-on-failure -j"$(nproc)" -LE bridge)
# The bridges' real-time closed loops (serve + mocap + bridge + fake drone against `run`, 10 cm)
# miss now and then on a shared 2-core VM (docs/known-gaps.md): one retry, and the failed attempt
# stays in the log.
(cd build && ctest --output-on-failure -L bridge --repeat until-pass:2)
tools/test_examples.sh build
echo "[test] the core alone: Eigen and GoogleTest, every other package hidden (build-core)"
hidden=""
for p in yaml-cpp nlohmann_json CLI11 octomap dynamicEDT3D CycloneDDS benchmark ompl; do
  hidden="$hidden -DCMAKE_DISABLE_FIND_PACKAGE_$p=ON"
done
# shellcheck disable=SC2086  # one -D argument per hidden package
cmake -S . -B build-core -DCMAKE_BUILD_TYPE=Release -DFLEETMPC_WITH_FLEET=OFF \
  -DFLEETMPC_WITH_MAPPING=OFF -DFLEETMPC_WITH_DDS=OFF -DFLEETMPC_BUILD_BENCHMARKS=OFF $hidden \
  > /dev/null
cmake --build build-core -j"$(nproc)" > /dev/null
(cd build-core && ctest --output-on-failure -j"$(nproc)")
echo "[test] map tests under AddressSanitizer + UBSan (build-asan)"
cmake -S . -B build-asan -DCMAKE_BUILD_TYPE=Release -DFLEETMPC_SANITIZE=ON \
  -DFLEETMPC_BUILD_BENCHMARKS=OFF > /dev/null
cmake --build build-asan -j"$(nproc)" --target fleetmpc_mapping_tests fleetmpc > /dev/null
ASAN_OPTIONS=detect_leaks=1:abort_on_error=0 UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 \
  build-asan/test/fleetmpc_mapping_tests
echo "[test] fuzzing: 30 s per target (tools/fuzz.sh, build-fuzz)"
tools/fuzz.sh --seconds 30
