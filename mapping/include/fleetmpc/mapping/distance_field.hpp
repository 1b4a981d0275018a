#pragma once
/// Euclidean distance to the nearest occupied voxel over a flight volume, precomputed once on a
/// dense grid of voxel centres and answered by trilinear interpolation: O(1), continuous, no
/// allocation and no tree search per query.
#include <algorithm>
#include <array>
#include <cmath>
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
  /// Distance and its gradient (the gradient of the interpolant, piecewise trilinear). Inline
  /// (below): the map term calls it per drone, stage and GMRES product.
  double distanceAndGradient(const Vec3& p, Vec3* gradient) const;
  /// distanceAndGradient at n points (coordinates x, y, z; answers d, gx, gy, gz; n entries
  /// each), point by point the same arithmetic. In an AVX2 build four points at a time on four
  /// lanes, their 8 x 4 corners fetched by gathers, when all four lie inside volume() (else the
  /// scalar rule for those four); a last group of fewer than four runs the same way with its last
  /// point repeated. A fleet's map term asks for all drones of a stage at once.
  void distanceAndGradientBatch(const double* x, const double* y, const double* z, int n, double* d,
                                double* gx, double* gy, double* gz) const;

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
  std::size_t memoryBytes() const { return dist_.size() * sizeof(Node); }
  /// Cells of the transient grid the transform ran on (volume padded by max_distance) and its
  /// peak scratch memory.
  std::size_t buildCellCount() const { return build_cells_; }
  std::size_t buildScratchBytes() const { return build_scratch_bytes_; }
  double buildSeconds() const { return build_seconds_; }

 private:
  friend class DistanceFieldLanes;  // the four-lane interpolant
                                    // (mapping/src/distance_field_lanes.hpp)
  double interpolate(double x, double y, double z, double* gx, double* gy, double* gz) const;
  void buildExact(const OccupancyMap& map, const KeyBox& grid);
  void buildDynamicEdt3d(const OccupancyMap& map, const KeyBox& grid);

  Box3 volume_, requested_;
  std::array<int, 3> n_{0, 0, 0};
  std::array<int, 3> key_min_{0, 0, 0};  ///< OcTree key of node (0, 0, 0)
  double h_ = 0.0, inv_h_ = 0.0, max_distance_ = 0.0;
  UnknownSpace unknown_ = UnknownSpace::kOccupied;
  EdtMethod method_ = EdtMethod::kExact;
  using Node = float;  ///< 4 bytes per node (held as double: 1 % faster updates, twice the memory)
  std::vector<Node> dist_;  ///< node (i, j, k) at i + n_x (j + n_y k)
  /// Node indices fit the 32-bit lanes of the gathers (always, below 2^31 - 1 nodes).
  bool int32_index_ = false;
  std::size_t build_cells_ = 0, build_scratch_bytes_ = 0;
  double build_seconds_ = 0.0;
};

namespace detail {
// Clamp written so that NaN maps to lo (a NaN query then gives NaN from the offset, never an
// out-of-range index).
inline double clampTo(double v, double lo, double hi) {
  return v > lo ? (v < hi ? v : hi) : lo;
}
}  // namespace detail

inline double DistanceField::interpolate(double x, double y, double z, double* gx, double* gy,
                                         double* gz) const {
  // Cell (i, j, k) and the position t in it; the upper face of the last cell belongs to it.
  const double u[3] = {(x - volume_.min.x()) * inv_h_, (y - volume_.min.y()) * inv_h_,
                       (z - volume_.min.z()) * inv_h_};
  int c[3];
  double t[3];
  for (int a = 0; a < 3; ++a) {
    c[a] = std::min(static_cast<int>(u[a]), n_[a] - 2);
    t[a] = u[a] - c[a];
  }
  const std::size_t sx = 1, sy = std::size_t(n_[0]), sz = std::size_t(n_[0]) * n_[1];
  const Node* p = &dist_[c[0] + sy * c[1] + sz * c[2]];
  const double c000 = p[0], c100 = p[sx], c010 = p[sy], c110 = p[sx + sy];
  const double c001 = p[sz], c101 = p[sx + sz], c011 = p[sy + sz], c111 = p[sx + sy + sz];
  const double tx = t[0], ty = t[1], tz = t[2];
  const double c00 = c000 + tx * (c100 - c000), c10 = c010 + tx * (c110 - c010);
  const double c01 = c001 + tx * (c101 - c001), c11 = c011 + tx * (c111 - c011);
  const double c0 = c00 + ty * (c10 - c00), c1 = c01 + ty * (c11 - c01);
  if (gx) {
    // The gradient of the trilinear interpolant: x differences interpolated in y and z, and so on.
    const double dx0 = (c100 - c000) + ty * ((c110 - c010) - (c100 - c000));
    const double dx1 = (c101 - c001) + ty * ((c111 - c011) - (c101 - c001));
    *gx = (dx0 + tz * (dx1 - dx0)) * inv_h_;
    *gy = ((c10 - c00) + tz * ((c11 - c01) - (c10 - c00))) * inv_h_;
    *gz = (c1 - c0) * inv_h_;
  }
  return c0 + tz * (c1 - c0);
}

inline double DistanceField::distanceAndGradient(const Vec3& p, Vec3* gradient) const {
  double gx, gy, gz;
  const Vec3 &lo = volume_.min, &hi = volume_.max;
  if (p.x() >= lo.x() && p.x() <= hi.x() && p.y() >= lo.y() && p.y() <= hi.y() && p.z() >= lo.z() &&
      p.z() <= hi.z()) {  // inside (NaN fails every compare): the interpolant
    const double d = interpolate(p.x(), p.y(), p.z(), &gx, &gy, &gz);
    *gradient = Vec3(gx, gy, gz);
    return d;
  }
  const double cx = detail::clampTo(p.x(), lo.x(), hi.x());
  const double cy = detail::clampTo(p.y(), lo.y(), hi.y());
  const double cz = detail::clampTo(p.z(), lo.z(), hi.z());
  const double d = interpolate(cx, cy, cz, &gx, &gy, &gz);
  const double ox = p.x() - cx, oy = p.y() - cy, oz = p.z() - cz;
  const double s2 = ox * ox + oy * oy + oz * oz;
  if (s2 == 0.0) {  // outside by less than the square root of the smallest double
    *gradient = Vec3(gx, gy, gz);
    return d;
  }
  const double s = std::sqrt(s2);
  const double lower_bound = d - s;
  if (lower_bound <= 0.0) {
    gradient->setZero();
    return 0.0;
  }
  // d/dp of D(clamp(p)) has no component along clamped axes; d/dp |p - c| = (p - c) / s.
  *gradient = Vec3((ox == 0.0 ? gx : 0.0) - ox / s, (oy == 0.0 ? gy : 0.0) - oy / s,
                   (oz == 0.0 ? gz : 0.0) - oz / s);
  return lower_bound;
}

}  // namespace fleetmpc
