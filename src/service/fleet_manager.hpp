#pragma once
// `fleetmpc serve`: the fleet manager over DDS.
#include <cstdint>
#include <functional>
#include <string>

#include "fleetmpc/fleet/controller.hpp"
#include "service_config.hpp"

namespace fleetmpc::service {

struct ManagerOptions {
  double duration_s = 0.0;  ///< stop after this long (wall time); 0: until SIGINT/SIGTERM
  /// Lock-step with `fleetmpc sim --lockstep`: an update runs when every joined drone has a new
  /// state, at the time stamped in it (simulated time), instead of on the monotonic clock.
  bool lockstep = false;
  bool quiet = false;
  /// Journal of the targets and scheduled steps (journal.hpp): read on start (resumed), written
  /// on a writer thread after every accepted target; an accepted target's ack waits for that
  /// write. Empty: no journal.
  std::string journal_path;
  /// Called on the manager's thread after every update with the number of updates so far (tests:
  /// e.g. the allocation check of the steady-state loop). Empty: nothing is called.
  std::function<void(uint64_t)> after_update;
  /// Called on the manager's thread before every solve with the number of updates so far and the
  /// controller (tests: fault injection, e.g. a poisoned warm start). Empty: nothing is called.
  std::function<void(uint64_t, FleetController&)> before_update;
};

struct ManagerReport {
  uint64_t updates = 0, deadline_misses = 0, rebuilds = 0, in_place_resizes = 0;
  double solve_us_p50 = 0, solve_us_p99 = 0, solve_us_max = 0;
  /// Where a miss came from: the latest start after its deadline (the thread woke late: the
  /// scheduler) and the longest update, start to end (solve, takes and writes).
  double max_start_late_ms = 0, max_update_ms = 0;
  uint64_t brake_commands = 0;  ///< commands replaced by the drone's own hover (braking check)
  /// Commands replaced by the drone's hover because its plan entered the map's keep-out.
  uint64_t plan_unsafe_commands = 0;
  /// Paths planned (map), and the longest planning time [s] (on the worker thread).
  uint64_t paths_planned = 0;
  double max_plan_s = 0.0;
  /// Tries to plan round parked or silent drones a drone stalled behind (map, issue 18).
  uint64_t drone_replans = 0;
  /// Mutual stalls where a drone gave way (waited off the other's path: the larger id).
  uint64_t yields = 0;
};

/// Runs the manager until the duration ends or a stop is requested.
ManagerReport runFleetManager(const FleetConfig& config, const ManagerOptions& options);

}  // namespace fleetmpc::service
