#include "fleetmpc/mapping/distance_field.hpp"

#include <dynamicEDT3D/dynamicEDTOctomap.h>
#include <octomap/OcTree.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "distance_field_lanes.hpp"

namespace fleetmpc {
namespace {

constexpr int kMaxKey = 65535;  // OcTree keys are 16-bit

std::string boxText(const Box3& b) {
  std::ostringstream os;
  os << "[" << b.min.x() << ", " << b.min.y() << ", " << b.min.z() << "] .. [" << b.max.x() << ", "
     << b.max.y() << ", " << b.max.z() << "]";
  return os.str();
}

std::size_t cellCount(const KeyBox& k) {
  std::size_t n = 1;
  for (int a = 0; a < 3; ++a) n *= static_cast<std::size_t>(k.max[a] - k.min[a] + 1);
  return n;
}

/// One exact 1-D squared distance transform, in place: f[q] <- min_p f[p] + (q - p)^2
/// (Felzenszwalb & Huttenlocher, algorithm DT(f)). v, z: scratch of n and n + 1 entries.
void squaredDistance1d(float* f, int n, std::vector<double>& f_copy, std::vector<int>& v,
                       std::vector<double>& z) {
  for (int q = 0; q < n; ++q) f_copy[q] = f[q];
  int k = 0;
  v[0] = 0;
  z[0] = -std::numeric_limits<double>::infinity();
  z[1] = std::numeric_limits<double>::infinity();
  // z[0] = -inf ends the pop loop, and every f is finite (capped), so s is finite.
  for (int q = 1; q < n; ++q) {
    const double fq = f_copy[q] + double(q) * q;
    double s = (fq - (f_copy[v[k]] + double(v[k]) * v[k])) / (2.0 * (q - v[k]));
    while (s <= z[k]) {
      --k;
      s = (fq - (f_copy[v[k]] + double(v[k]) * v[k])) / (2.0 * (q - v[k]));
    }
    ++k;
    v[k] = q;
    z[k] = s;
    z[k + 1] = std::numeric_limits<double>::infinity();
  }
  k = 0;
  for (int q = 0; q < n; ++q) {
    while (z[k + 1] < q) ++k;
    const double d = q - v[k];
    f[q] = static_cast<float>(d * d + f_copy[v[k]]);
  }
}

}  // namespace

const char* toString(UnknownSpace u) {
  return u == UnknownSpace::kOccupied ? "occupied" : "free";
}
const char* toString(EdtMethod m) {
  return m == EdtMethod::kExact ? "exact" : "dynamicedt3d";
}

void DistanceFieldSettings::validate() const {
  if (!(std::isfinite(max_distance) && max_distance > 0.0)) {
    throw std::invalid_argument("DistanceFieldSettings.max_distance must be > 0 (got " +
                                std::to_string(max_distance) + ")");
  }
  if (max_cells < 8) {
    throw std::invalid_argument("DistanceFieldSettings.max_cells must be >= 8 (got " +
                                std::to_string(max_cells) + ")");
  }
  if (arena) {
    if (!arena->min.allFinite() || !arena->max.allFinite() ||
        !(arena->min.array() < arena->max.array()).all()) {
      throw std::invalid_argument("DistanceFieldSettings.arena must have finite min < max (got " +
                                  boxText(*arena) + ")");
    }
  }
}

DistanceField::DistanceField(const OccupancyMap& map, const DistanceFieldSettings& s) {
  s.validate();
  const auto t0 = std::chrono::steady_clock::now();
  h_ = map.resolution();
  inv_h_ = 1.0 / h_;
  max_distance_ = s.max_distance;
  unknown_ = s.unknown;
  method_ = s.method;

  requested_ = map.bounds();
  if (s.arena) {
    requested_.min = requested_.min.cwiseMax(s.arena->min);
    requested_.max = requested_.max.cwiseMin(s.arena->max);
    if (!(requested_.min.array() < requested_.max.array()).all()) {
      throw MapError("map file '" + map.source() + "': flight volume " + boxText(*s.arena) +
                     " lies outside the map bounds " + boxText(map.bounds()));
    }
  }

  // Nodes: centres of the voxels that intersect the volume, plus one on each side (so the volume's
  // outer half voxels are interpolated too). Key k has its centre at (k - 2^15 + 1/2) h.
  const int offset = 1 << (map.tree().getTreeDepth() - 1);
  // In doubles, clamped to the key range before any cast: a huge max_distance or a tiny voxel
  // must give a clear "too many cells" error, not an integer overflow.
  auto toKey = [](double v) {
    return static_cast<int>(std::clamp(v, -1.0, static_cast<double>(kMaxKey) + 1.0));
  };
  const int pad = toKey(std::ceil(max_distance_ * inv_h_)) + 1;
  KeyBox lattice, grid;
  for (int a = 0; a < 3; ++a) {
    const int lo = toKey(std::floor(requested_.min[a] * inv_h_ + 1e-9) + offset - 1);
    const int hi = toKey(std::ceil(requested_.max[a] * inv_h_ - 1e-9) + offset);
    lattice.min[a] = std::max(0, lo);
    lattice.max[a] = std::min(kMaxKey, hi);
    // The transform runs on a grid padded by max_distance, so that obstacles just outside the
    // volume count. Beyond the map bounds all is unknown: one layer of it stands for all of it
    // (the nearest unknown cell to any cell inside the map lies in that layer).
    const KeyBox& mk = map.keyBounds();
    grid.min[a] = std::max({0, lattice.min[a] - pad, std::min(lattice.min[a], mk.min[a] - 1)});
    grid.max[a] =
        std::min({kMaxKey, lattice.max[a] + pad, std::max(lattice.max[a], mk.max[a] + 1)});
    n_[a] = lattice.max[a] - lattice.min[a] + 1;
    key_min_[a] = lattice.min[a];
    volume_.min[a] = (lattice.min[a] - offset + 0.5) * h_;
    volume_.max[a] = (lattice.max[a] - offset + 0.5) * h_;
  }
  build_cells_ = cellCount(grid);
  if (build_cells_ > s.max_cells) {
    throw MapError("map file '" + map.source() + "': the distance field over " +
                   boxText(requested_) + " needs " + std::to_string(build_cells_) +
                   " cells (more than max_cells = " + std::to_string(s.max_cells) +
                   "); give a smaller arena or a coarser map");
  }
  dist_.assign(cellCount(lattice), 0.0);
  int32_index_ = dist_.size() < static_cast<std::size_t>(INT32_MAX);
  if (method_ == EdtMethod::kExact) {
    buildExact(map, grid);
  } else {
    buildDynamicEdt3d(map, grid);
  }
  build_seconds_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

void DistanceField::buildExact(const OccupancyMap& map, const KeyBox& grid) {
  const octomap::OcTree& tree = map.tree();
  const int gx = grid.max[0] - grid.min[0] + 1, gy = grid.max[1] - grid.min[1] + 1,
            gz = grid.max[2] - grid.min[2] + 1;
  // Squared distances in cells, capped at `cap` (above max_distance): capping the input of each
  // separable pass at c leaves every output below c exact, and keeps the values small integers
  // that a float holds exactly.
  const double cap_cells = std::min(std::ceil(max_distance_ * inv_h_), kMaxKey + 1.0) + 2.0;
  const float cap = static_cast<float>(cap_cells * cap_cells);
  const float unknown_value = unknown_ == UnknownSpace::kOccupied ? 0.0f : cap;
  std::vector<float> sq(build_cells_, unknown_value);
  build_scratch_bytes_ = sq.size() * sizeof(float);
  const auto index = [&](int x, int y, int z) {
    return static_cast<std::size_t>(x) + static_cast<std::size_t>(gx) * (y + std::size_t(gy) * z);
  };

  // Rasterise the known leaves that differ from the unknown default (pruned leaves are cubes).
  octomap::OcTreeKey kmin, kmax;
  for (int a = 0; a < 3; ++a) {
    kmin[a] = static_cast<octomap::key_type>(std::max(grid.min[a], map.keyBounds().min[a]));
    kmax[a] = static_cast<octomap::key_type>(std::min(grid.max[a], map.keyBounds().max[a]));
  }
  const int depth = static_cast<int>(tree.getTreeDepth());
  for (auto it = tree.begin_leafs_bbx(kmin, kmax), end = tree.end_leafs_bbx(); it != end; ++it) {
    const float value = tree.isNodeOccupied(*it) ? 0.0f : cap;
    if (value == unknown_value) continue;
    const int span = 1 << (depth - static_cast<int>(it.getDepth()));
    const octomap::OcTreeKey lo = it.getIndexKey();
    int a0[3], a1[3];
    for (int a = 0; a < 3; ++a) {
      a0[a] = std::max(static_cast<int>(lo[a]), grid.min[a]) - grid.min[a];
      a1[a] = std::min(static_cast<int>(lo[a]) + span - 1, grid.max[a]) - grid.min[a];
    }
    for (int z = a0[2]; z <= a1[2]; ++z) {
      for (int y = a0[1]; y <= a1[1]; ++y) {
        std::fill(&sq[index(a0[0], y, z)], &sq[index(a1[0], y, z)] + 1, value);
      }
    }
  }

  // Three separable passes. Lines that are all free (cap) stay so; skipping them is exact.
  const int longest = std::max({gx, gy, gz});
  std::vector<float> line(longest);
  std::vector<double> f_copy(longest), z_env(longest + 1);
  std::vector<int> v_env(longest);
  build_scratch_bytes_ += longest * (sizeof(float) + 2 * sizeof(double) + sizeof(int));
  const auto pass = [&](int n, std::size_t stride, std::size_t start) {
    bool any = false;
    for (int q = 0; q < n; ++q) {
      line[q] = std::min(sq[start + q * stride], cap);
      any = any || line[q] < cap;
    }
    if (!any) return;
    squaredDistance1d(line.data(), n, f_copy, v_env, z_env);
    for (int q = 0; q < n; ++q) sq[start + q * stride] = std::min(line[q], cap);
  };
  for (int z = 0; z < gz; ++z)
    for (int y = 0; y < gy; ++y) pass(gx, 1, index(0, y, z));
  for (int z = 0; z < gz; ++z)
    for (int x = 0; x < gx; ++x) pass(gy, std::size_t(gx), index(x, 0, z));
  for (int y = 0; y < gy; ++y)
    for (int x = 0; x < gx; ++x) pass(gz, std::size_t(gx) * gy, index(x, y, 0));

  // Keep the lattice nodes only, as metres.
  const float dmax = static_cast<float>(max_distance_);
  const float h = static_cast<float>(h_);
  std::size_t out = 0;
  for (int k = 0; k < n_[2]; ++k) {
    for (int j = 0; j < n_[1]; ++j) {
      for (int i = 0; i < n_[0]; ++i) {
        const float s = sq[index(key_min_[0] - grid.min[0] + i, key_min_[1] - grid.min[1] + j,
                                 key_min_[2] - grid.min[2] + k)];
        dist_[out++] = std::min(std::sqrt(s) * h, dmax);
      }
    }
  }
}

void DistanceField::buildDynamicEdt3d(const OccupancyMap& map, const KeyBox& grid) {
  // DynamicEDT3D switches on change detection of the tree it watches; this is the only write to
  // the map, undone below, so the map stays logically const.
  auto& tree = const_cast<octomap::OcTree&>(map.tree());
  const octomap::point3d bbx_min = tree.keyToCoord(
      octomap::OcTreeKey(octomap::key_type(grid.min[0]), octomap::key_type(grid.min[1]),
                         octomap::key_type(grid.min[2])));
  const octomap::point3d bbx_max = tree.keyToCoord(
      octomap::OcTreeKey(octomap::key_type(grid.max[0]), octomap::key_type(grid.max[1]),
                         octomap::key_type(grid.max[2])));
  // dataCell (24 bytes) + the bool occupancy grid, as allocated by DynamicEDT3D.
  build_scratch_bytes_ = build_cells_ * 25;
  {
    DynamicEDTOctomap edt(static_cast<float>(max_distance_), &tree, bbx_min, bbx_max,
                          unknown_ == UnknownSpace::kOccupied);
    edt.update();
    const float dmax = static_cast<float>(max_distance_);
    std::size_t out = 0;
    for (int k = 0; k < n_[2]; ++k) {
      for (int j = 0; j < n_[1]; ++j) {
        for (int i = 0; i < n_[0]; ++i) {
          const octomap::OcTreeKey key(octomap::key_type(key_min_[0] + i),
                                       octomap::key_type(key_min_[1] + j),
                                       octomap::key_type(key_min_[2] + k));
          const float d = edt.getDistance(key);
          if (d < 0.0f) {
            throw std::logic_error("DistanceField: lattice node outside DynamicEDT3D's box");
          }
          dist_[out++] = std::min(d, dmax);
        }
      }
    }
  }
  tree.enableChangeDetection(false);
}

double DistanceField::distance(const Vec3& p) const {
  const double cx = detail::clampTo(p.x(), volume_.min.x(), volume_.max.x());
  const double cy = detail::clampTo(p.y(), volume_.min.y(), volume_.max.y());
  const double cz = detail::clampTo(p.z(), volume_.min.z(), volume_.max.z());
  const double d = interpolate(cx, cy, cz, nullptr, nullptr, nullptr);
  const double ox = p.x() - cx, oy = p.y() - cy, oz = p.z() - cz;
  const double s2 = ox * ox + oy * oy + oz * oz;
  if (s2 == 0.0) return d;
  const double lower_bound = d - std::sqrt(s2);  // 1-Lipschitz: true distance >= D(c) - |p - c|
  return lower_bound <= 0.0 ? 0.0 : lower_bound;
}

void DistanceField::distanceAndGradientBatch(const double* x, const double* y, const double* z,
                                             int n, double* d, double* gx, double* gy,
                                             double* gz) const {
  const auto scalar = [&](int k) {
    Vec3 g;
    d[k] = distanceAndGradient(Vec3(x[k], y[k], z[k]), &g);
    gx[k] = g.x();
    gy[k] = g.y();
    gz[k] = g.z();
  };
#if FLEETMPC_FIELD_LANES
  if (!int32_index_) {
    for (int k = 0; k < n; ++k) scalar(k);
    return;
  }
  const DistanceFieldLanes lanes4(*this);
  for (int k = 0; k < n; k += 4) {
    __m256d px, py, pz, vd, vgx, vgy, vgz;
    const int lanes = n - k < 4 ? n - k : 4;
    if (lanes == 4) {
      px = _mm256_loadu_pd(x + k);
      py = _mm256_loadu_pd(y + k);
      pz = _mm256_loadu_pd(z + k);
    } else {  // the last point in the spare lanes
      const int i1 = k + (lanes > 1 ? 1 : 0), i2 = k + (lanes > 2 ? 2 : lanes - 1);
      const int il = k + lanes - 1;
      px = _mm256_setr_pd(x[k], x[i1], x[i2], x[il]);
      py = _mm256_setr_pd(y[k], y[i1], y[i2], y[il]);
      pz = _mm256_setr_pd(z[k], z[i1], z[i2], z[il]);
    }
    lanes4.query(px, py, pz, &vd, &vgx, &vgy, &vgz);
    if (lanes == 4) {
      _mm256_storeu_pd(d + k, vd);
      _mm256_storeu_pd(gx + k, vgx);
      _mm256_storeu_pd(gy + k, vgy);
      _mm256_storeu_pd(gz + k, vgz);
    } else {  // the first `lanes` lanes only
      const __m256i mask =
          _mm256_cmpgt_epi64(_mm256_set1_epi64x(lanes), _mm256_setr_epi64x(0, 1, 2, 3));
      _mm256_maskstore_pd(d + k, mask, vd);
      _mm256_maskstore_pd(gx + k, mask, vgx);
      _mm256_maskstore_pd(gy + k, mask, vgy);
      _mm256_maskstore_pd(gz + k, mask, vgz);
    }
  }
#else
  for (int k = 0; k < n; ++k) scalar(k);
#endif
}

}  // namespace fleetmpc
