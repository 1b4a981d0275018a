#pragma once
// `fleetmpc sim`: simulated AR.Drones over DDS.
#include <string>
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
  /// Ids of the configuration's drones to serve (empty: all of them), so that each drone can run
  /// in its own process (fault tests). Every id must be configured.
  std::vector<int> drones;
  /// CSV of the true plant state of each served drone at every state tick (empty: none):
  /// mono_ns,drone,x,y,z,psi,vx,vy,hovering (CLOCK_MONOTONIC); flushed every ~100 ms and at exit.
  std::string truth_path;
  /// CSV of every command received for a served drone (empty: none):
  /// mono_ns,drone,mode,state_seq,state_age_s,computed_age_s,applied: state_age_s is the receipt
  /// minus the publication of the state state_seq, computed_age_s the command's stamp minus that
  /// state's (its age when the manager computed the command), applied 0 for a command ignored as
  /// older than the watchdog.
  std::string command_log_path;
};

struct SimulatorReport {
  long steps = 0;                  ///< state publications per drone
  long watchdog_hovers = 0;        ///< times a drone fell back to hover
  long rogue_commands = 0;         ///< commands from a writer other than the manager's, ignored
  long stale_commands = 0;         ///< commands older than the watchdog on arrival, ignored
  std::vector<double> latency_us;  ///< state written -> command for it received (per command)
};

SimulatorReport runDroneSimulator(const FleetConfig& config, const SimulatorOptions& options);

}  // namespace fleetmpc::service
