#pragma once
/// Synthetic OctoMap maps from a small YAML description (boxes, pillars, walls, rows of shelves),
/// so that tests and factory scenarios have maps nobody draws by hand.
///
/// Schema (lengths in metres; every key listed is required unless a default is given; unknown keys
/// are errors):
///
///     resolution: 0.05                      # voxel edge [m], in [0.001, 10]
///     bounds: {min: [x, y, z], max: [x, y, z]}   # mapped volume: free unless a shape fills it
///     shapes:                               # may be empty (then map make refuses: no obstacle)
///       - {type: box, min: [x, y, z], max: [x, y, z]}
///       - {type: pillar, center: [x, y], radius: r, z: [z0, z1]}        # vertical cylinder
///       - {type: wall, from: [x, y], to: [x, y], thickness: t, z: [z0, z1]}  # vertical slab
///       - {type: shelf_row, origin: [x, y], axis: x, count: n, length: l, depth: w,
///          height: h, gap: g, z0: 0}
///
/// `z` defaults to the bounds' z range. A shelf row is `count` solid boxes of length x depth x
/// height, the first with its lowest corner at (origin, z0), laid along `axis` (x or y) with `gap`
/// between them; z0 defaults to bounds.min z. A voxel is occupied when its centre is inside a
/// shape; only voxels whose centres lie inside the bounds are mapped. A body (one entry of shapes)
/// given twice, the same type with the same numbers, is an error, as is a key given twice.
#include <string>
#include <variant>
#include <vector>

#include "fleetmpc/core/types.hpp"
#include "fleetmpc/mapping/occupancy_map.hpp"

namespace fleetmpc {

struct BoxShape {
  Vec3 min = Vec3::Zero(), max = Vec3::Zero();
};
struct PillarShape {
  double cx = 0.0, cy = 0.0, radius = 0.0, z0 = 0.0, z1 = 0.0;
};
struct WallShape {
  double x0 = 0.0, y0 = 0.0, x1 = 0.0, y1 = 0.0, thickness = 0.0, z0 = 0.0, z1 = 0.0;
};
struct ShelfRowShape {
  double ox = 0.0, oy = 0.0;
  int axis = 0;  ///< 0: along x, 1: along y
  int count = 0;
  double length = 0.0, depth = 0.0, height = 0.0, gap = 0.0, z0 = 0.0;
  /// The i-th shelf as a box, i in [0, count).
  BoxShape shelf(int i) const;
};
using MapShape = std::variant<BoxShape, PillarShape, WallShape, ShelfRowShape>;

/// True when the point p lies inside the shape (boundary included).
bool shapeContains(const MapShape& shape, const Vec3& p);

struct MapSpec {
  double resolution = 0.05;
  Box3 bounds;
  std::vector<MapShape> shapes;
};

/// Reads a spec; a bad file gives MapError "FILE:key: fault" (key path like shapes[2].radius).
MapSpec loadMapSpec(const std::string& path);

/// Builds the map with OctoMap's API: every voxel centre inside the bounds is set free, or
/// occupied when inside a shape, at the clamping limits (as a .bt stores them); then pruned.
/// `source` names the spec in messages. Throws MapError if no voxel is occupied.
OccupancyMap makeMap(const MapSpec& spec, const std::string& source);

/// Writes the map with OcTree::writeBinary. Throws MapError if the file cannot be written.
void writeBinaryMap(const OccupancyMap& map, const std::string& path);

}  // namespace fleetmpc
