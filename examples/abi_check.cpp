// ABI check: loads a scenario file, runs it with runScenario and writes the run outputs (the
// library's trajectory.csv, as `fleetmpc run` does) and, read through this program's own view of
// the public types, the layout of the types and an exact digest of the trajectory. Built once
// with the compiler's default flags and once with the libraries' -march (tools/test_examples.sh
// compares both with `fleetmpc run`).
#include <cstdint>
#include <cstdio>
#include <cstring>

#include "fleetmpc/fleet/runner.hpp"
#include "fleetmpc/fleet/scenario.hpp"

namespace {

// FNV-1a over the bits of every double: equal digests are bit-for-bit equal trajectories.
std::uint64_t digest(const fleetmpc::RunResult& r) {
  std::uint64_t h = 1469598103934665603ull;
  auto add = [&h](double v) {
    std::uint64_t b;
    std::memcpy(&b, &v, sizeof b);
    for (int i = 0; i < 8; ++i) h = (h ^ ((b >> (8 * i)) & 0xff)) * 1099511628211ull;
  };
  for (const fleetmpc::TrajectoryRow& row : r.rows) {
    add(row.t);
    add(row.drone);
    for (int i = 0; i < 6; ++i) add(row.state[i]);
    for (int i = 0; i < 4; ++i) add(row.u[i]);
    for (int i = 0; i < 4; ++i) add(row.ref[i]);
    add(row.residual);
  }
  return h;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace fleetmpc;
  if (argc != 3) {
    std::fprintf(stderr, "usage: abi_check SCENARIO.yaml OUT_DIR\n");
    return 2;
  }
  const Scenario sc = loadScenario(argv[1]);
  const RunResult r = runScenario(sc);
  writeRunOutputs(r, argv[2]);
  const TrajectoryRow& last = r.rows.back();
  std::printf("layout: DroneSpec %zu/%zu Scenario %zu/%zu TrajectoryRow %zu/%zu\n",
              sizeof(DroneSpec), alignof(DroneSpec), sizeof(Scenario), alignof(Scenario),
              sizeof(TrajectoryRow), alignof(TrajectoryRow));
  std::printf("rows %zu, digest %016llx\n", r.rows.size(),
              static_cast<unsigned long long>(digest(r)));
  std::printf("final state %.17g %.17g %.17g %.17g\n", last.state[0], last.state[1], last.state[2],
              last.state[3]);
  for (const DroneSummary& d : r.drones)
    for (const PhaseSummary& p : d.phases)
      std::printf("phase %.2f final_err %.17g\n", p.t, p.final_err_m);
  return 0;
}
