#pragma once
// `fleetmpc sim`: simulated AR.Drones over DDS.
#include <vector>

#include "service_config.hpp"

namespace fleetmpc::service {

struct SimulatorOptions {
  /// Stop after this long: wall seconds, or simulated seconds in lock-step. 0: until a signal.
  double duration_s = 0.0;
  /// Lock-step: publish the states of step k (stamped k * dt, simulated time), wait for the
  /// command computed from them, integrate dt, repeat. Deterministic; equal to `fleetmpc run`.
  bool lockstep = false;
  /// Lock-step paced by the wall clock (a step starts every dt): latency benchmarks.
  bool paced = false;
  bool quiet = false;
};

struct SimulatorReport {
  long steps = 0;                  ///< state publications per drone
  long watchdog_hovers = 0;        ///< times a drone fell back to hover
  long rogue_commands = 0;         ///< commands from a writer other than the manager's, ignored
  std::vector<double> latency_us;  ///< state written -> command for it received (per command)
};

SimulatorReport runDroneSimulator(const FleetConfig& config, const SimulatorOptions& options);

}  // namespace fleetmpc::service
