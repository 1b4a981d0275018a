#pragma once
// Random start/goal pairs in a scenario's map (issue 18): drawn in free space (seeded), refused
// when the goal is not connected to the start, else planned and, in closed loop, flown by one
// drone with the map term, its global path and the plan check. tools/random_goals.sh and
// tools/bench_planning.sh report them; a short version runs in CI (test_map_scenarios.cpp).
#include <string>
#include <vector>

#include "fleetmpc/core/types.hpp"
#include "fleetmpc/mapping/path_planner.hpp"

namespace fleetmpc {

struct RandomGoalSettings {
  int pairs = 50;
  unsigned seed = 1;
  double min_distance = 2.0;  ///< [m] between start and goal
  bool closed_loop = true;    ///< fly each pair (else: plan only)
  /// Starts as far from the map as targets must be (hold clearance). false: any free start, also
  /// within the map sigmoid's steep band, where the initial solve can return a plan into the map
  /// (the plan check then brakes: the drone is safe but stays).
  bool start_hold = true;
  /// Extra simulated time beyond path length / max speed [s] before a run counts as not arrived.
  double slack_s = 20.0;
};

struct RandomGoalRun {
  Vec3 start = Vec3::Zero(), goal = Vec3::Zero();
  double straight_m = 0.0;
  bool refused = false;
  std::string refusal;  ///< the check's message (PathPlanner::describe)
  double plan_s = 0.0, path_m = 0.0;
  bool detour = false;  ///< the straight line does not keep the keep-out
  // Closed loop:
  bool arrived = false;
  double arrival_s = 0.0;
  double lower_bound_s = 0.0;  ///< path length / the model's top speed b_f / -a_f
  double min_map_distance_m = 0.0;
  long inside_occupied = 0;  ///< plant instants (1 ms) inside an occupied voxel
  int plan_unsafe_updates = 0;
  double final_error_m = 0.0;  ///< distance from the goal at the end
};

struct RandomGoalReport {
  std::string scenario;
  double keep_out = 0.0;
  std::vector<RandomGoalRun> runs;
};

/// One round of the fleet version: every drone of the scenario from its start to a goal drawn in
/// free space, all flying at once, each on its own global path.
struct RandomFleetRound {
  int drones = 0, arrived = 0;
  int refused = 0;           ///< goals not connected to their drone's start (drawn again, counted)
  long inside_occupied = 0;  ///< plant instants, over all drones
  double min_map_distance_m = 0.0;  ///< over all drones
  double min_separation_m = 0.0;    ///< closest pair
  double last_arrival_s = 0.0;      ///< of the drones that arrived
  /// Per drone that arrived: arrival time / (path length / top speed).
  std::vector<double> time_over_bound;
  std::vector<double> plan_s;  ///< every path planned in the round (re-plans included)
  int drone_replans = 0;
};

struct RandomFleetReport {
  std::string scenario;
  double keep_out = 0.0, pair_keep_out = 0.0;
  std::vector<RandomFleetRound> rounds;
};

/// The fleet version (`fleetmpc map goals --fleet`): `settings.pairs` rounds; in each, every
/// drone of the scenario starts where the scenario puts it and gets a goal drawn at its hold
/// clearance, at least min_distance from its start and 2.5 pair keep-outs from the other goals
/// (the fleets' spacing rule), seeded. Throws ConfigError / MapError as `run`.
RandomFleetReport runRandomFleet(const std::string& path, const RandomGoalSettings& settings);

/// Draws and runs the pairs in the map of the scenario at `path` (its first drone's model and
/// weights, the scenario's solver and map settings). Throws ConfigError / MapError as `run`.
RandomGoalReport runRandomGoals(const std::string& path, const RandomGoalSettings& settings);

}  // namespace fleetmpc
