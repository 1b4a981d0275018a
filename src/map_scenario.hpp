#pragma once
// A scenario's `map:` section: static obstacles from an OctoMap map (mapping/) wired into the
// fleet run (fleet/) as one MapAvoidanceCost over all drones and two per-drone probes. This is the
// one place that knows both layers; neither knows the other.
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "fleetmpc/fleet/plan_check.hpp"
#include "fleetmpc/fleet/runner.hpp"
#include "fleetmpc/mapping/distance_field.hpp"
#include "fleetmpc/mapping/occupancy_map.hpp"
#include "fleetmpc/mapping/path_planner.hpp"

namespace fleetmpc {

/// The map of a scenario, loaded and with its distance field built.
struct ScenarioMap {
  std::string source;  ///< the map file, or the spec it was made from
  std::shared_ptr<const OccupancyMap> map;
  std::shared_ptr<const DistanceField> field;
  SigmoidParams sigmoid;  ///< the map term; sigmoid.d is the keep-out from the nearest voxel
  /// map.planner: global paths on the field (keep_out is sigmoid.d), and how drones follow them.
  PathPlannerSettings planner_settings;
  bool plan_paths = true;  ///< map.planner.enabled
  /// [m] map.planner.lookahead: the carrot's distance along the path; 0: the fleet's
  /// approach_distance (the controller's own carrot on the straight line), 1.5 m without one.
  double lookahead = 0.0;
  /// [m] map.plan_check_tolerance: a predicted point nearer than sigmoid.d minus this to an
  /// occupied voxel makes the plan unsafe (the drone brakes to hover).
  double plan_check_tolerance = 0.02;
  /// Built by buildPlanner over the run's arena (shrunk by its margin); null before.
  std::shared_ptr<const PathPlanner> planner;
};

/// What the planning of a run did (addPlanningToRun fills it while the run goes).
struct PlanningLog {
  std::vector<double> plan_seconds;  ///< per path planned
  int replans = 0;                   ///< of those, after the carrot was blocked
  /// Re-plans round parked drones (stalled behind one), tries that found the way closed
  /// included.
  int drone_replans = 0;
  /// Mutual stalls where a drone gave way (the larger id waited off the other's path).
  int yields = 0;
  int failures = 0;                 ///< planning refused mid-flight (the drone tracked its target)
  std::vector<double> path_length;  ///< per drone, of its last path [m]
  double track_seconds = 0.0;  ///< spent choosing carrots (planning excluded), over all updates
  long track_calls = 0;
};

/// Reads the `map:` section of the scenario file, if it has one:
///   map:
///     file: PATH          # a .bt or .ot map, or
///     spec: PATH          # a map spec (as for `fleetmpc map make`), built at load
///     unknown: occupied   # or free (default occupied: nothing unseen is flyable)
///     volume: [xmin, ymin, zmin, xmax, ymax, zmax]   # flight volume (default: the map bounds)
///     max_distance: 3.0   # [m] the field is exact up to here
///     sigmoid: {a: 3, b: 30, d: 0.5}
/// Paths are relative to the scenario file. Bad content: ConfigError "FILE: map.KEY: fault";
/// a bad map: MapError naming the map file.
std::optional<ScenarioMap> loadScenarioMap(const std::string& scenario_path);

/// The arena a run with this map flies in: the scenario's arena intersected with the map's volume
/// (the distance field's requested volume; faces it tightens are named "map volume" in messages),
/// and the scenario validated again in it. Throws ConfigError naming the drone, the point and the
/// face when a start or a target lies outside (by the margin), or when the two do not overlap.
void restrictArenaToMap(const ScenarioMap& map, Scenario* scenario);

/// The clearance a target needs to be held within half the arrival radius against the map term's
/// push (the smallest over the scenario's position weights q, qf and its horizon).
double holdClearance(const SigmoidParams& sigmoid, const Scenario& scenario);

/// Builds map.planner over the scenario's arena shrunk by its margin (after restrictArenaToMap).
/// Throws MapError when the grid is too large.
void buildPlanner(ScenarioMap* map, const Scenario& scenario);

/// The start and goal checks of `fleetmpc run`: every drone's initial position and targets must lie
/// in the flight volume, outside occupied voxels and the keep-out, and (targets) be connected to
/// the start through free space. Throws ConfigError "FILE: drone ID: target K (t = T s): (x, y, z)
/// is ...; nearest free point (x, y, z), D m away" for the first that is not.
void checkScenarioPoints(const ScenarioMap& map, const Scenario& scenario);

/// The distance field as the plan check's static clearance (PlanChecker, fleet/): the field must
/// outlive the checker.
StaticClearance mapClearance(const DistanceField& field);

/// With map.planner.enabled: each drone tracks a carrot along a global path to its target (planned
/// when the target changes, again when the carrot stays blocked), and every plan is checked before
/// its command (plan_check). Without planning only the plan check. Returns the log it fills.
std::shared_ptr<PlanningLog> addPlanningToRun(const ScenarioMap& map, const Scenario& scenario,
                                              RunOptions* options);

/// Prints per drone the min map distance, the time inside occupied voxels, arrival and unsafe
/// plans; returns 0, or 1 when a drone entered an occupied voxel or did not arrive (allow_fail:
/// always 0, the failures still printed).
int reportMapRun(const ScenarioMap& map, const Scenario& scenario, const RunResult& run,
                 const PlanningLog* log, bool allow_fail);

/// Adds the map term for every drone and the probes "min_map_distance_m" (the field, minimum over
/// the 1 ms plant instants) and "inside_occupied" (the raw octree: plant instants inside an
/// occupied voxel) to the run.
void addMapToRun(const ScenarioMap& map, RunOptions* options);

/// Writes DIR/map_slice.csv (x, y of the occupied voxels at the altitudes the drones flew, for the
/// xy plots), atomically. Returns the number of cells written.
int writeMapSlice(const ScenarioMap& map, const RunResult& run, const std::string& dir);

}  // namespace fleetmpc
