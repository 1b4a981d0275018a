#include "fleetmpc/mapping/map_spec.hpp"

#include <octomap/OcTree.h>
#include <yaml-cpp/yaml.h>

#include "fleetmpc/core/yaml_duplicates.hpp"

#include <algorithm>
#include <cmath>
#include <initializer_list>
#include <memory>
#include <set>
#include <sstream>

namespace fleetmpc {
namespace {

/// A "body" is one entry of `shapes:` (a box, pillar, wall or shelf row: a solid the map fills).
/// Two entries of the same type with the same numbers are the same body given twice: the map
/// would not change, so it is a copy-paste slip (the second was meant to go elsewhere) and an
/// error. This is the body's type and numbers, to compare them.
std::vector<double> bodyKey(const MapShape& shape) {
  struct Visitor {
    std::vector<double> operator()(const BoxShape& b) const {
      return {b.min.x(), b.min.y(), b.min.z(), b.max.x(), b.max.y(), b.max.z()};
    }
    std::vector<double> operator()(const PillarShape& p) const {
      return {p.cx, p.cy, p.radius, p.z0, p.z1};
    }
    std::vector<double> operator()(const WallShape& w) const {
      return {w.x0, w.y0, w.x1, w.y1, w.thickness, w.z0, w.z1};
    }
    std::vector<double> operator()(const ShelfRowShape& s) const {
      return {s.ox,  s.oy, double(s.axis), double(s.count), s.length, s.depth, s.height,
              s.gap, s.z0};
    }
  };
  std::vector<double> key = std::visit(Visitor{}, shape);
  key.insert(key.begin(), double(shape.index()));
  return key;
}

constexpr double kMinResolution = 1e-3;  // [m] a 1 mm voxel: finer than any sensor maps
constexpr double kMaxResolution = 10.0;  // [m] coarser blurs every indoor obstacle away

/// Reads one YAML file, naming every fault as FILE:key: fault.
class SpecReader {
 public:
  explicit SpecReader(std::string path) : path_(std::move(path)) {}

  [[noreturn]] void fail(const std::string& key, const std::string& fault) const {
    throw MapError(path_ + ":" + key + ": " + fault);
  }

  void onlyKeys(const YAML::Node& n, const std::string& key,
                std::initializer_list<const char*> allowed) const {
    if (!n.IsMap()) fail(key, "must be a mapping");
    for (const auto& kv : n) {
      const std::string k = kv.first.as<std::string>();
      if (std::none_of(allowed.begin(), allowed.end(), [&](const char* a) { return k == a; })) {
        std::string list;
        for (const char* a : allowed) list += (list.empty() ? "" : ", ") + std::string(a);
        fail(join(key, k), "unknown key (expected one of: " + list + ")");
      }
    }
  }

  static std::string join(const std::string& parent, const std::string& child) {
    return parent.empty() ? child : parent + "." + child;
  }

  YAML::Node required(const YAML::Node& n, const std::string& parent, const char* k) const {
    const YAML::Node v = n[k];
    if (!v) fail(join(parent, k), "missing");
    return v;
  }

  double number(const YAML::Node& v, const std::string& key) const {
    if (!v.IsScalar()) fail(key, "must be a number");
    double x;
    try {
      x = v.as<double>();
    } catch (const YAML::Exception&) {
      fail(key, "must be a number (got '" + v.Scalar() + "')");
    }
    if (!std::isfinite(x)) fail(key, "must be finite");
    return x;
  }

  double positive(const YAML::Node& v, const std::string& key) const {
    const double x = number(v, key);
    if (!(x > 0.0)) fail(key, "must be > 0 (got " + v.Scalar() + ")");
    return x;
  }

  int count(const YAML::Node& v, const std::string& key) const {
    const double x = number(v, key);
    if (x != std::floor(x) || x < 1 || x > 10000) {
      fail(key, "must be an integer in [1, 10000] (got " + v.Scalar() + ")");
    }
    return static_cast<int>(x);
  }

  template <int N>
  Eigen::Matrix<double, N, 1> vector(const YAML::Node& v, const std::string& key) const {
    if (!v.IsSequence() || v.size() != N) {
      fail(key, "must be a list of " + std::to_string(N) + " numbers");
    }
    Eigen::Matrix<double, N, 1> out;
    for (int i = 0; i < N; ++i) out[i] = number(v[i], key + "[" + std::to_string(i) + "]");
    return out;
  }

  /// Optional [z0, z1] with z0 < z1, defaulting to the bounds' z range.
  void zRange(const YAML::Node& n, const std::string& key, const Box3& bounds, double* z0,
              double* z1) const {
    *z0 = bounds.min.z();
    *z1 = bounds.max.z();
    if (!n["z"]) return;
    const Eigen::Vector2d z = vector<2>(n["z"], join(key, "z"));
    if (!(z[0] < z[1])) fail(join(key, "z"), "must be [z0, z1] with z0 < z1");
    *z0 = z[0];
    *z1 = z[1];
  }

  MapShape shape(const YAML::Node& n, const std::string& key, const Box3& bounds) const {
    if (!n.IsMap()) fail(key, "must be a mapping with a 'type'");
    const std::string type = required(n, key, "type").as<std::string>();
    if (type == "box") {
      onlyKeys(n, key, {"type", "min", "max"});
      BoxShape b;
      b.min = vector<3>(required(n, key, "min"), join(key, "min"));
      b.max = vector<3>(required(n, key, "max"), join(key, "max"));
      if (!(b.min.array() < b.max.array()).all()) fail(key, "box needs min < max on every axis");
      return b;
    }
    if (type == "pillar") {
      onlyKeys(n, key, {"type", "center", "radius", "z"});
      PillarShape p;
      const Eigen::Vector2d c = vector<2>(required(n, key, "center"), join(key, "center"));
      p.cx = c[0];
      p.cy = c[1];
      p.radius = positive(required(n, key, "radius"), join(key, "radius"));
      zRange(n, key, bounds, &p.z0, &p.z1);
      return p;
    }
    if (type == "wall") {
      onlyKeys(n, key, {"type", "from", "to", "thickness", "z"});
      WallShape w;
      const Eigen::Vector2d a = vector<2>(required(n, key, "from"), join(key, "from"));
      const Eigen::Vector2d b = vector<2>(required(n, key, "to"), join(key, "to"));
      if ((a - b).norm() == 0.0) fail(join(key, "to"), "must differ from 'from'");
      w.x0 = a[0];
      w.y0 = a[1];
      w.x1 = b[0];
      w.y1 = b[1];
      w.thickness = positive(required(n, key, "thickness"), join(key, "thickness"));
      zRange(n, key, bounds, &w.z0, &w.z1);
      return w;
    }
    if (type == "shelf_row") {
      onlyKeys(n, key,
               {"type", "origin", "axis", "count", "length", "depth", "height", "gap", "z0"});
      ShelfRowShape s;
      const Eigen::Vector2d o = vector<2>(required(n, key, "origin"), join(key, "origin"));
      s.ox = o[0];
      s.oy = o[1];
      const std::string axis = required(n, key, "axis").as<std::string>();
      if (axis != "x" && axis != "y") fail(join(key, "axis"), "must be x or y (got " + axis + ")");
      s.axis = axis == "x" ? 0 : 1;
      s.count = count(required(n, key, "count"), join(key, "count"));
      s.length = positive(required(n, key, "length"), join(key, "length"));
      s.depth = positive(required(n, key, "depth"), join(key, "depth"));
      s.height = positive(required(n, key, "height"), join(key, "height"));
      s.gap = number(required(n, key, "gap"), join(key, "gap"));
      if (s.gap < 0.0) fail(join(key, "gap"), "must be >= 0");
      s.z0 = n["z0"] ? number(n["z0"], join(key, "z0")) : bounds.min.z();
      return s;
    }
    fail(join(key, "type"),
         "unknown shape type '" + type + "' (expected box, pillar, wall or shelf_row)");
  }

  MapSpec read() const {
    YAML::Node root;
    try {
      root = YAML::LoadFile(path_);
    } catch (const YAML::BadFile&) {
      throw MapError(path_ + ": cannot open the map spec");
    } catch (const YAML::ParserException& e) {
      throw MapError(path_ + ":" + std::to_string(e.mark.line + 1) + ":" +
                     std::to_string(e.mark.column + 1) + ": YAML syntax error: " + e.msg);
    }
    if (!root || root.IsNull()) fail("", "the spec is empty");
    const std::string duplicate = findDuplicateKey(root);
    if (!duplicate.empty()) throw MapError(path_ + ":" + duplicate);
    try {
      onlyKeys(root, "", {"resolution", "bounds", "shapes"});
      MapSpec spec;
      spec.resolution = positive(required(root, "", "resolution"), "resolution");
      if (spec.resolution < kMinResolution || spec.resolution > kMaxResolution) {
        fail("resolution",
             "must be in [0.001, 10] m, got " + required(root, "", "resolution").Scalar());
      }
      const YAML::Node b = required(root, "", "bounds");
      onlyKeys(b, "bounds", {"min", "max"});
      spec.bounds.min = vector<3>(required(b, "bounds", "min"), "bounds.min");
      spec.bounds.max = vector<3>(required(b, "bounds", "max"), "bounds.max");
      if (!(spec.bounds.min.array() < spec.bounds.max.array()).all()) {
        fail("bounds", "needs min < max on every axis");
      }
      // OcTree keys are 16 bits around the origin: coordinates within +-2^15 voxels.
      const double reach = 32767.0 * spec.resolution;
      if (spec.bounds.min.cwiseAbs().maxCoeff() > reach ||
          spec.bounds.max.cwiseAbs().maxCoeff() > reach) {
        fail("bounds",
             "exceed the octree's reach of +-" + std::to_string(reach) + " m at this resolution");
      }
      const YAML::Node shapes = required(root, "", "shapes");
      if (!shapes.IsSequence()) fail("shapes", "must be a list");
      std::vector<std::vector<double>> bodies;
      for (std::size_t i = 0; i < shapes.size(); ++i) {
        const std::string key = "shapes[" + std::to_string(i) + "]";
        spec.shapes.push_back(shape(shapes[i], key, spec.bounds));
        bodies.push_back(bodyKey(spec.shapes.back()));
        for (std::size_t j = 0; j < i; ++j) {
          if (bodies[j] == bodies[i]) {
            fail(key, "the same body as shapes[" + std::to_string(j) +
                          "] (same type and numbers): a body given twice");
          }
        }
      }
      return spec;
    } catch (const YAML::Exception& e) {  // e.g. a scalar where a map was expected
      throw MapError(path_ + ":" + std::to_string(e.mark.line + 1) + ": " + e.msg);
    }
  }

 private:
  std::string path_;
};

double distanceToSegment2d(double px, double py, const WallShape& w) {
  const double dx = w.x1 - w.x0, dy = w.y1 - w.y0;
  const double t =
      std::clamp(((px - w.x0) * dx + (py - w.y0) * dy) / (dx * dx + dy * dy), 0.0, 1.0);
  return std::hypot(px - (w.x0 + t * dx), py - (w.y0 + t * dy));
}

bool insideBox(const BoxShape& b, const Vec3& p) {
  return (p.array() >= b.min.array()).all() && (p.array() <= b.max.array()).all();
}

}  // namespace

BoxShape ShelfRowShape::shelf(int i) const {
  const double along = i * (length + gap);
  BoxShape b;
  const double x = ox + (axis == 0 ? along : 0.0), y = oy + (axis == 1 ? along : 0.0);
  const double sx = axis == 0 ? length : depth, sy = axis == 0 ? depth : length;
  b.min = Vec3(x, y, z0);
  b.max = Vec3(x + sx, y + sy, z0 + height);
  return b;
}

bool shapeContains(const MapShape& shape, const Vec3& p) {
  struct Visitor {
    const Vec3& p;
    bool operator()(const BoxShape& b) const { return insideBox(b, p); }
    bool operator()(const PillarShape& c) const {
      return p.z() >= c.z0 && p.z() <= c.z1 && std::hypot(p.x() - c.cx, p.y() - c.cy) <= c.radius;
    }
    bool operator()(const WallShape& w) const {
      return p.z() >= w.z0 && p.z() <= w.z1 &&
             distanceToSegment2d(p.x(), p.y(), w) <= 0.5 * w.thickness;
    }
    bool operator()(const ShelfRowShape& s) const {
      for (int i = 0; i < s.count; ++i) {
        if (insideBox(s.shelf(i), p)) return true;
      }
      return false;
    }
  };
  return std::visit(Visitor{p}, shape);
}

MapSpec loadMapSpec(const std::string& path) {
  return SpecReader(path).read();
}

namespace {
constexpr double kMaxMadeVoxels = 50e6;  // ~2 GB of octree nodes
}  // namespace

OccupancyMap makeMap(const MapSpec& spec, const std::string& source) {
  auto tree = std::make_unique<octomap::OcTree>(spec.resolution);
  const double h = spec.resolution;
  const int offset = 1 << (tree->getTreeDepth() - 1);
  // Voxels whose centres (i + 1/2) h lie inside the bounds.
  int lo[3], hi[3];
  for (int a = 0; a < 3; ++a) {
    lo[a] = static_cast<int>(std::ceil(spec.bounds.min[a] / h - 0.5 - 1e-9));
    hi[a] = static_cast<int>(std::floor(spec.bounds.max[a] / h - 0.5 + 1e-9));
    if (hi[a] < lo[a]) {
      throw MapError(source + ":bounds: thinner than one voxel of " + std::to_string(h) + " m");
    }
  }
  // Every voxel of the bounds becomes a tree node: refuse what would not fit in memory (an octree
  // node is ~40 bytes) instead of running for minutes into an out-of-memory kill.
  const double voxels = double(hi[0] - lo[0] + 1) * (hi[1] - lo[1] + 1) * (hi[2] - lo[2] + 1);
  if (voxels > kMaxMadeVoxels) {
    throw MapError(source + ":resolution: " + std::to_string(h) + " m over these bounds gives " +
                   std::to_string(voxels) + " voxels, more than " + std::to_string(kMaxMadeVoxels) +
                   "; coarsen the resolution or shrink the bounds");
  }
  // Values at the clamping limits, as a .bt stores them: the map reads back identical.
  const float occupied = tree->getClampingThresMaxLog(), free = tree->getClampingThresMinLog();
  std::size_t occupied_count = 0;
  for (int k = lo[2]; k <= hi[2]; ++k) {
    for (int j = lo[1]; j <= hi[1]; ++j) {
      for (int i = lo[0]; i <= hi[0]; ++i) {
        const Vec3 c((i + 0.5) * h, (j + 0.5) * h, (k + 0.5) * h);
        const bool inside = std::any_of(spec.shapes.begin(), spec.shapes.end(),
                                        [&](const MapShape& s) { return shapeContains(s, c); });
        occupied_count += inside;
        const octomap::OcTreeKey key(octomap::key_type(i + offset), octomap::key_type(j + offset),
                                     octomap::key_type(k + offset));
        tree->setNodeValue(key, inside ? occupied : free, /*lazy_eval=*/true);
      }
    }
  }
  if (occupied_count == 0) {
    throw MapError(source + ":shapes: no shape covers a voxel centre inside the bounds");
  }
  tree->updateInnerOccupancy();
  tree->prune();
  return OccupancyMap(std::move(tree), source);
}

void writeBinaryMap(const OccupancyMap& map, const std::string& path) {
  if (!map.tree().writeBinaryConst(path)) {
    throw MapError("map file '" + path + "': cannot be written");
  }
}

}  // namespace fleetmpc
