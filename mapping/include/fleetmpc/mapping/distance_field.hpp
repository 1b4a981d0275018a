#pragma once
/// Euclidean distance to the nearest occupied voxel over a flight volume, precomputed once on a
/// dense grid of voxel centres and answered by trilinear interpolation: O(1), continuous, no
/// allocation and no tree search per query.
#include <array>
#include <cstddef>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "fleetmpc/core/types.hpp"
#include "fleetmpc/mapping/occupancy_map.hpp"

namespace fleetmpc {

/// How unseen space (inside the map bounds but never observed, and everything outside the map
/// bounds) enters the field. Occupied is the safe side: nothing unseen is assumed flyable.
enum class UnknownSpace { kOccupied, kFree };

/// Which Euclidean distance transform fills the grid.
enum class EdtMethod {
  /// Exact squared EDT by separable 1-D lower envelopes of parabolas (Felzenszwalb & Huttenlocher,
  /// "Distance Transforms of Sampled Functions", 2012) over a rasterised occupancy grid. Default:
  /// exact, 4 bytes per cell while building, and 7-16x faster than DynamicEDT3D on the real maps
  /// (0.30-0.56 s against 3.0-8.7 s, mapping/README.md).
  kExact,
  /// DynamicEDT3D (OctoMap's distribution, Lau et al.): brushfire propagation up to max_distance.
  /// Kept as a cross-check of the exact transform and for comparison of build times.
  kDynamicEdt3d,
};

const char* toString(UnknownSpace u);
const char* toString(EdtMethod m);

/// Settings of a distance field. Defaults in code; ranges in comments; one validate().
struct DistanceFieldSettings {
  /// Flight volume: the map's bounds clipped to this box when given. Must overlap the map.
  std::optional<Box3> arena;
  UnknownSpace unknown = UnknownSpace::kOccupied;
  /// Distances are exact up to here and saturate at it [m], > 0. Obstacles up to this far outside
  /// the flight volume are included. It must exceed the distance at which every map cost term and
  /// its gradient are negligible (requiredFieldDistance in map_avoidance_cost.hpp; 2.28 m + one
  /// voxel diagonal for the paper's a = 6, b = 3, d = 1), otherwise the cost would be flat where it
  /// should already push. 3 m covers the paper's sigmoid at any map resolution up to 0.4 m.
  double max_distance = 3.0;
  EdtMethod method = EdtMethod::kExact;
  /// Refuse to allocate more grid cells than this (build scratch included), >= 8. 4 bytes/cell
  /// stored with kExact; DynamicEDT3D needs ~25 bytes/cell while building.
  std::size_t max_cells = 200'000'000;
  void validate() const;
};

/// Distance field over a flight volume of an OccupancyMap.
///
/// Grid nodes sit on the centres of the map's finest voxels, covering every voxel that intersects
/// the flight volume plus one node on each side, so the whole requested volume is interpolated.
/// Node values are the exact Euclidean distance from the node to the nearest occupied (or, with
/// UnknownSpace::kOccupied, unknown) voxel centre, min'ed with max_distance. The obstacle surface
/// lies up to half a voxel (sqrt(3)/2 at corners) nearer than the centre it is measured to.
///
/// Outside the grid box (volume()), a query at p returns max(0, D(c) - |p - c|) where c is p
/// projected onto the box and D the interpolated field: by the triangle inequality a lower bound of
/// the true distance (conservative), continuous with the inside, and its gradient points back
/// into the volume, so a prediction that leaves the volume is pulled back rather than released.
class DistanceField {
 public:
  /// Builds the field (once, at map load). Throws MapError naming the map file if the volume does
  /// not overlap the map or needs more than max_cells; std::invalid_argument for bad settings.
  DistanceField(const OccupancyMap& map, const DistanceFieldSettings& settings = {});

  /// Distance [m] at p, see the class comment for points outside volume().
  double distance(const Vec3& p) const;
  /// Distance and its gradient (the gradient of the interpolant, piecewise trilinear).
  double distanceAndGradient(const Vec3& p, Vec3* gradient) const;

  /// Box spanned by the grid nodes; it contains the requested flight volume.
  const Box3& volume() const { return volume_; }
  /// The requested flight volume (map bounds clipped to the arena).
  const Box3& requestedVolume() const { return requested_; }
  double resolution() const { return h_; }
  double maxDistance() const { return max_distance_; }
  UnknownSpace unknownSpace() const { return unknown_; }
  EdtMethod method() const { return method_; }
  /// Grid nodes per axis.
  const std::array<int, 3>& dims() const { return n_; }
  std::size_t nodeCount() const { return dist_.size(); }
  /// Memory held by the field after the build (the node grid).
  std::size_t memoryBytes() const { return dist_.size() * sizeof(float); }
  /// Cells of the transient grid the transform ran on (volume padded by max_distance) and its
  /// peak scratch memory.
  std::size_t buildCellCount() const { return build_cells_; }
  std::size_t buildScratchBytes() const { return build_scratch_bytes_; }
  double buildSeconds() const { return build_seconds_; }

 private:
  double interpolate(double x, double y, double z, double* gx, double* gy, double* gz) const;
  void buildExact(const OccupancyMap& map, const KeyBox& grid);
  void buildDynamicEdt3d(const OccupancyMap& map, const KeyBox& grid);

  Box3 volume_, requested_;
  std::array<int, 3> n_{0, 0, 0};
  std::array<int, 3> key_min_{0, 0, 0};  ///< OcTree key of node (0, 0, 0)
  double h_ = 0.0, inv_h_ = 0.0, max_distance_ = 0.0;
  UnknownSpace unknown_ = UnknownSpace::kOccupied;
  EdtMethod method_ = EdtMethod::kExact;
  std::vector<float> dist_;  ///< node (i, j, k) at i + n_x (j + n_y k)
  std::size_t build_cells_ = 0, build_scratch_bytes_ = 0;
  double build_seconds_ = 0.0;
};

}  // namespace fleetmpc
