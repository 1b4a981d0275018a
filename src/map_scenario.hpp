#pragma once
// A scenario's `map:` section: static obstacles from an OctoMap map (mapping/) wired into the
// fleet run (fleet/) as one MapAvoidanceCost over all drones and two per-drone probes. This is the
// one place that knows both layers; neither knows the other.
#include <memory>
#include <optional>
#include <string>

#include "fleetmpc/fleet/runner.hpp"
#include "fleetmpc/mapping/distance_field.hpp"
#include "fleetmpc/mapping/occupancy_map.hpp"

namespace fleetmpc {

/// The map of a scenario, loaded and with its distance field built.
struct ScenarioMap {
  std::string source;  ///< the map file, or the spec it was made from
  std::shared_ptr<const OccupancyMap> map;
  std::shared_ptr<const DistanceField> field;
  SigmoidParams sigmoid;  ///< the map term; sigmoid.d is the keep-out from the nearest voxel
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

/// Adds the map term for every drone and the probes "min_map_distance_m" (the field, minimum over
/// the 1 ms plant instants) and "inside_occupied" (the raw octree: plant instants inside an
/// occupied voxel) to the run.
void addMapToRun(const ScenarioMap& map, RunOptions* options);

/// Writes DIR/map_slice.csv (x, y of the occupied voxels at the altitudes the drones flew, for the
/// xy plots), atomically. Returns the number of cells written.
int writeMapSlice(const ScenarioMap& map, const RunResult& run, const std::string& dir);

}  // namespace fleetmpc
