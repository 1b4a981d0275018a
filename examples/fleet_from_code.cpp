// Four drones swapping the corners of a 4 m square (config/fleet_swap4.yaml), built in code (no
// YAML) and flown with runScenario: the stacked fleet controller with pairwise avoidance on the
// simulated plant. Prints each drone's arrival and the minimum separation.
#include <cstdio>

#include "fleetmpc/fleet/runner.hpp"
#include "fleetmpc/fleet/scenario.hpp"

int main() {
  using namespace fleetmpc;
  Scenario sc;
  sc.name = "fleet_from_code";
  sc.duration = 20.0;
  sc.solver.max_correctors = 2;
  sc.pair_avoidance.sigmoid = SigmoidParams{3.0, 30.0, 1.0};  // a, b, keep-out d = 1 m
  sc.pair_avoidance.lateral_bias = 2.0;  // breaks the symmetric crossing at the centre
  sc.pair_avoidance.approach_distance = 1.5;
  const double corner[4][2] = {{-2, -2}, {2, -2}, {2, 2}, {-2, 2}};
  for (int i = 0; i < 4; ++i) {
    DroneSpec d;
    d.id = i;
    d.initial_state << corner[i][0], corner[i][1], 1.0, 0, 0, 0;
    const double* opposite = corner[(i + 2) % 4];
    // Hover for a second, then fly to the opposite corner.
    d.targets = {{0.0, d.initial_state},
                 {1.0, (Vec6() << opposite[0], opposite[1], 1.0, 0, 0, 0).finished()}};
    sc.drones.push_back(d);
  }
  sc.validate();

  const RunResult r = runScenario(sc);
  int arrived = 0;
  for (const DroneSummary& d : r.drones) {
    arrived += d.arrived;
    if (d.arrival_s) {
      std::printf("drone %d: arrived at %.1f s\n", d.id, *d.arrival_s);
    } else {
      std::printf("drone %d: did not arrive\n", d.id);
    }
  }
  const double sep = r.closest_pair ? r.closest_pair->distance_m : 0.0;
  std::printf("fleet_from_code: %d of 4 arrived, min separation %.3f m (keep-out %.2f m)\n",
              arrived, sep, sc.pair_avoidance.sigmoid.d);
  return arrived == 4 && sep > 0.5 ? 0 : 1;
}
