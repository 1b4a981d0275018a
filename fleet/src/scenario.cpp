#include "fleetmpc/fleet/scenario.hpp"

#include <yaml-cpp/yaml.h>

#include "fleetmpc/core/yaml_duplicates.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>
#include <thread>

namespace fleetmpc {
namespace {

// Reads YAML nodes into the settings structs, one key at a time, so that every fault names the
// file, the full key path and the offending value.
class Reader {
 public:
  explicit Reader(std::string source) : source_(std::move(source)) {}

  [[noreturn]] void fail(const std::string& key, const std::string& fault) const {
    throw ConfigError(source_ + ": " + key + ": " + fault);
  }

  static std::string describe(const YAML::Node& n) {
    std::string what;
    if (n.IsScalar()) {
      what = "'" + n.Scalar() + "'";
    } else if (n.IsSequence()) {
      what = "a list";
    } else if (n.IsMap()) {
      what = "a map";
    } else {
      what = "nothing";
    }
    if (n.Mark().line >= 0) what += " (line " + std::to_string(n.Mark().line + 1) + ")";
    return what;
  }

  /// Checks that `node` is a map whose keys are all allowed and that the required ones exist.
  void keys(const YAML::Node& node, const std::string& path, const std::set<std::string>& allowed,
            const std::set<std::string>& required) const {
    if (!node.IsMap())
      fail(path.empty() ? "(top level)" : path, "must be a map, got " + describe(node));
    for (const auto& kv : node) {
      // `? [a, b]: v` or `{[a]: v}`: a list or map as a key (as<std::string> would throw).
      if (!kv.first.IsScalar())
        fail(path.empty() ? "(top level)" : path, "keys must be names, got " + describe(kv.first));
      const std::string k = kv.first.Scalar();
      if (!allowed.count(k)) {
        std::string list;
        for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
        fail(join(path, k), "unknown key (allowed: " + list + ")");
      }
    }
    for (const auto& r : required) {
      if (!node[r]) fail(join(path, r), "missing required key");
    }
  }

  static std::string join(const std::string& path, const std::string& key) {
    return path.empty() ? key : path + "." + key;
  }

  double number(const YAML::Node& n, const std::string& path) const {
    if (!n.IsScalar()) fail(path, "must be a number, got " + describe(n));
    double v;
    try {
      v = n.as<double>();
    } catch (const YAML::Exception&) {
      fail(path, "must be a number, got " + describe(n));
    }
    if (!std::isfinite(v)) fail(path, "must be finite, got " + describe(n));
    return v;
  }

  double fraction(const YAML::Node& n, const std::string& path) const {
    const double v = number(n, path);
    if (!(v >= 0.0 && v < 1.0)) fail(path, "must be in [0, 1), got " + describe(n));
    return v;
  }

  double openUnit(const YAML::Node& n, const std::string& path) const {
    const double v = number(n, path);
    if (!(v > 0.0 && v < 1.0)) fail(path, "must be in (0, 1), got " + describe(n));
    return v;
  }

  long integer(const YAML::Node& n, const std::string& path) const {
    if (!n.IsScalar()) fail(path, "must be an integer, got " + describe(n));
    long v;
    try {
      v = n.as<long>();
    } catch (const YAML::Exception&) {
      fail(path, "must be an integer, got " + describe(n));
    }
    return v;
  }

  /// "1e-09" as "1e-9": the bounds of the range messages.
  static std::string num(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%g", v);
    std::string out = buf;
    for (const char* pad : {"e-0", "e+0"}) {
      const auto at = out.find(pad);
      if (at != std::string::npos) out.erase(at + 2, 1);
    }
    const auto plus = out.find("e+");
    if (plus != std::string::npos) out.erase(plus + 1, 1);
    return out;
  }

  /// A number in [lo, hi] (an open end when lo_open/hi_open): otherwise "must be in [lo, hi]
  /// UNIT, got VALUE". The ranges and their reasons: docs/config.md.
  double range(const YAML::Node& n, const std::string& path, double lo, double hi, const char* unit,
               bool lo_open = false, bool hi_open = false) const {
    const double v = number(n, path);
    if (v < lo || v > hi || (lo_open && v == lo) || (hi_open && v == hi)) {
      fail(path, "must be in " + std::string(lo_open ? "(" : "[") + num(lo) + ", " + num(hi) +
                     (hi_open ? ")" : "]") + (*unit ? " " : "") + unit + ", got " + describe(n));
    }
    return v;
  }

  /// An integer in [lo, hi]: otherwise "must be in [lo, hi], got VALUE".
  int integerIn(const YAML::Node& n, const std::string& path, long lo, long hi) const {
    const long v = integer(n, path);
    if (v < lo || v > hi) {
      fail(path, "must be an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) +
                     "], got " + describe(n));
    }
    return static_cast<int>(v);
  }

  bool boolean(const YAML::Node& n, const std::string& path) const {
    bool v = false;
    if (!n.IsScalar() || !YAML::convert<bool>::decode(n, v)) {
      fail(path, "must be true or false, got " + describe(n));
    }
    return v;
  }

  std::string text(const YAML::Node& n, const std::string& path) const {
    if (!n.IsScalar()) fail(path, "must be a string, got " + describe(n));
    return n.Scalar();
  }

  /// A list of exactly `sizes` numbers (one of the allowed sizes).
  Vec vector(const YAML::Node& n, const std::string& path, std::initializer_list<int> sizes) const {
    std::string allowed;
    for (int s : sizes) allowed += (allowed.empty() ? "" : " or ") + std::to_string(s);
    if (!n.IsSequence())
      fail(path, "must be a list of " + allowed + " numbers, got " + describe(n));
    bool ok = false;
    for (int s : sizes) ok = ok || static_cast<int>(n.size()) == s;
    if (!ok) {
      fail(path, "must have " + allowed + " entries, got " + std::to_string(n.size()) + " " +
                     describe(n));
    }
    Vec v(n.size());
    for (std::size_t i = 0; i < n.size(); ++i) {
      v[i] = number(n[i], path + "[" + std::to_string(i) + "]");
    }
    return v;
  }

  template <int N>
  Eigen::Matrix<double, N, 1> fixed(const YAML::Node& n, const std::string& path) const {
    return vector(n, path, {N});
  }

  /// N numbers, each in [lo, hi].
  template <int N>
  Eigen::Matrix<double, N, 1> fixedIn(const YAML::Node& n, const std::string& path, double lo,
                                      double hi, const char* unit) const {
    Eigen::Matrix<double, N, 1> v = fixed<N>(n, path);
    for (int i = 0; i < N; ++i)
      v[i] = range(n[i], path + "[" + std::to_string(i) + "]", lo, hi, unit);
    return v;
  }

  const std::string& source() const { return source_; }

 private:
  std::string source_;
};

/// The parameters of a model type from the registry's ranges (docs/reference.md lists them).
ModelParameters readModelParameters(const Reader& rd, const YAML::Node& n, const std::string& path,
                                    const DroneModelRegistry::Entry& e,
                                    std::vector<std::string> allowed) {
  for (const ModelParameter& p : e.parameters) allowed.push_back(p.name);
  rd.keys(n, path, std::set<std::string>(allowed.begin(), allowed.end()), {});
  ModelParameters out;
  for (const ModelParameter& p : e.parameters) {
    out[p.name] = n[p.name] ? rd.range(n[p.name], Reader::join(path, p.name), p.min, p.max,
                                       p.unit.c_str(), p.min_open)
                            : p.default_value;
  }
  return out;
}

/// drones[].model: `type` (a DroneModelRegistry type, default velocity) and its parameters.
DroneModelSpec readDroneModel(const Reader& rd, const YAML::Node& n, const std::string& path) {
  if (!n.IsMap()) rd.fail(path, "must be a map, got " + Reader::describe(n));
  DroneModelSpec m;
  if (n["type"]) m.type = rd.text(n["type"], Reader::join(path, "type"));
  const DroneModelRegistry& registry = DroneModelRegistry::instance();
  const DroneModelRegistry::Entry* e = registry.find(m.type);
  if (!e) {
    std::string names;
    for (const std::string& t : registry.types()) names += (names.empty() ? "" : ", ") + t;
    rd.fail(Reader::join(path, "type"),
            "unknown drone model type '" + m.type + "' (registered: " + names + ")");
  }
  m.parameters = readModelParameters(rd, n, path, *e, {"type"});
  return m;
}

/// plant.model: the simulated plant is the velocity model (fleet/src/plant.cpp).
VelocityDroneParams readPlantModel(const Reader& rd, const YAML::Node& n, const std::string& path) {
  if (!n.IsMap()) rd.fail(path, "must be a map, got " + Reader::describe(n));
  const DroneModelRegistry::Entry* e = DroneModelRegistry::instance().find("velocity");
  return VelocityDroneModel::paramsFrom(readModelParameters(rd, n, path, *e, {}));
}

/// a, b, d of a map whose keys the caller has checked.
SigmoidParams readSigmoidFields(const Reader& rd, const YAML::Node& n, const std::string& path) {
  SigmoidParams s;
  if (n["a"]) s.a = rd.range(n["a"], path + ".a", 0.0, 1e3, "1/m^2", true);
  if (n["b"]) s.b = rd.range(n["b"], path + ".b", 0.0, 1e4, "", true);
  if (n["d"]) s.d = rd.range(n["d"], path + ".d", 0.0, 50.0, "m", true);
  return s;
}

SigmoidParams readSigmoid(const Reader& rd, const YAML::Node& n, const std::string& path) {
  rd.keys(n, path, {"a", "b", "d"}, {});
  return readSigmoidFields(rd, n, path);
}

SolverSettings readSolver(const Reader& rd, const YAML::Node& n) {
  const std::string p = "solver";
  rd.keys(n, p,
          {"horizon", "stages", "fd_step", "kmax", "gmres_tolerance", "zeta", "sampling_period",
           "init_max_iterations", "init_tolerance", "init_kmax", "divergence_residual",
           "max_correctors", "corrector_threshold", "corrector_kmax", "linearized_products", "mode",
           "time_budget", "tolerance", "threads"},
          {});
  SolverSettings s;
  if (n["horizon"]) s.horizon = rd.range(n["horizon"], p + ".horizon", 0.0, 10.0, "s", true);
  if (n["stages"]) s.stages = rd.integerIn(n["stages"], p + ".stages", 1, 200);
  if (n["fd_step"]) s.fd_step = rd.range(n["fd_step"], p + ".fd_step", 1e-9, 1e-1, "s");
  if (n["kmax"]) s.kmax = rd.integerIn(n["kmax"], p + ".kmax", 1, 100);
  if (n["gmres_tolerance"]) {
    s.gmres_tolerance = rd.fraction(n["gmres_tolerance"], p + ".gmres_tolerance");
  }
  if (n["zeta"]) s.zeta = rd.range(n["zeta"], p + ".zeta", 0.0, 1e3, "1/s", true);
  if (n["sampling_period"]) {
    s.sampling_period = rd.range(n["sampling_period"], p + ".sampling_period", 1e-3, 1.0, "s");
  }
  if (n["init_max_iterations"]) {
    s.init_max_iterations =
        rd.integerIn(n["init_max_iterations"], p + ".init_max_iterations", 1, 1000);
  }
  if (n["init_tolerance"])
    s.init_tolerance = rd.range(n["init_tolerance"], p + ".init_tolerance", 1e-15, 1.0, "");
  if (n["init_kmax"]) s.init_kmax = rd.integerIn(n["init_kmax"], p + ".init_kmax", 1, 500);
  if (n["divergence_residual"]) {
    s.divergence_residual =
        rd.range(n["divergence_residual"], p + ".divergence_residual", 1e-6, 1e12, "");
  }
  if (n["max_correctors"])
    s.max_correctors = rd.integerIn(n["max_correctors"], p + ".max_correctors", 0, 20);
  if (n["corrector_threshold"]) {
    s.corrector_threshold =
        rd.range(n["corrector_threshold"], p + ".corrector_threshold", 1e-12, 1e6, "");
  }
  if (n["corrector_kmax"]) {
    s.corrector_kmax = rd.integerIn(n["corrector_kmax"], p + ".corrector_kmax", 1, 100);
    // The corrector's GMRES runs in the update's workspace of kmax Krylov vectors, which would
    // cut a larger value to kmax without a word.
    if (s.corrector_kmax > s.kmax) {
      rd.fail(p + ".corrector_kmax", "must be <= solver.kmax (" + std::to_string(s.kmax) +
                                         "), got " + std::to_string(s.corrector_kmax));
    }
  }
  if (n["threads"]) s.threads = rd.integerIn(n["threads"], p + ".threads", 1, 64);
  if (n["linearized_products"]) {
    s.linearized_products = rd.boolean(n["linearized_products"], p + ".linearized_products");
  }
  if (n["mode"]) {
    const std::string mode = rd.text(n["mode"], p + ".mode");
    if (mode == "continuation") {
      s.mode = SolverMode::kContinuation;
    } else if (mode == "converged") {
      s.mode = SolverMode::kConverged;
    } else {
      rd.fail(p + ".mode",
              "must be 'continuation' or 'converged', got " + Reader::describe(n["mode"]));
    }
  }
  if (n["time_budget"]) {
    s.time_budget = rd.range(n["time_budget"], p + ".time_budget", 0.0, 10.0, "s");
  }
  if (n["tolerance"]) s.tolerance = rd.range(n["tolerance"], p + ".tolerance", 1e-12, 1.0, "");
  return s;
}

/// [x, y, z, psi] or [x, y, z, psi, vx, vy]: positions within 10 km [m], yaw within 1000 rad (the
/// solver unwraps it), speeds within 100 m/s.
Vec6 readState(const Reader& rd, const YAML::Node& n, const std::string& path,
               std::initializer_list<int> sizes = {4, 6}) {
  const Vec v = rd.vector(n, path, sizes);
  Vec6 s = Vec6::Zero();
  for (int i = 0; i < v.size(); ++i) {
    const std::string at = path + "[" + std::to_string(i) + "]";
    if (i < 3) {
      s[i] = rd.range(n[i], at, -1e4, 1e4, "m");
    } else if (i == 3) {
      s[i] = rd.range(n[i], at, -1e3, 1e3, "rad");
    } else {
      s[i] = rd.range(n[i], at, -100.0, 100.0, "m/s");
    }
  }
  return s;
}

DroneSpec readDrone(const Reader& rd, const YAML::Node& n, const std::string& p) {
  rd.keys(n, p, {"id", "radius", "model", "initial_state", "weights", "bounds", "targets"},
          {"id", "initial_state", "targets"});
  DroneSpec d;
  d.id = rd.integerIn(n["id"], p + ".id", 0, 1000000);
  if (n["radius"]) d.radius = rd.range(n["radius"], p + ".radius", 0.0, 5.0, "m", true);
  if (n["model"]) {
    d.model = readDroneModel(rd, n["model"], p + ".model");
  } else {
    d.model.parameters = DroneModelRegistry::instance().complete(d.model.type, {});
  }
  d.initial_state = readState(rd, n["initial_state"], p + ".initial_state", {6});
  if (const YAML::Node w = n["weights"]) {
    rd.keys(w, p + ".weights", {"q", "r", "qf"}, {});
    if (w["q"]) d.q = rd.fixedIn<6>(w["q"], p + ".weights.q", 0.0, 1e6, "");
    d.qf = d.q;  // paper: terminal weight = Q unless given
    if (w["r"]) d.r = rd.fixedIn<4>(w["r"], p + ".weights.r", 0.0, 1e6, "");
    if (w["qf"]) d.qf = rd.fixedIn<6>(w["qf"], p + ".weights.qf", 0.0, 1e6, "");
  }
  if (const YAML::Node b = n["bounds"]) {
    const std::string bp = p + ".bounds";
    rd.keys(b, bp, {"umin", "umax", "method", "r_slack", "dummy_floor", "update_margin", "knee"},
            {});
    if (b["umin"]) d.umin = rd.fixedIn<4>(b["umin"], bp + ".umin", -100.0, 100.0, "");
    if (b["umax"]) d.umax = rd.fixedIn<4>(b["umax"], bp + ".umax", -100.0, 100.0, "");
    for (int i = 0; i < 4; ++i) {
      if (!(d.umin[i] < d.umax[i])) {
        rd.fail(bp + ".umin[" + std::to_string(i) + "]", "must be below umax (" +
                                                             std::to_string(d.umax[i]) + "), got " +
                                                             std::to_string(d.umin[i]));
      }
      if (d.umin[i] > 0.0 || d.umax[i] < 0.0) {
        rd.fail(bp, "the box must contain 0 (the hover command) for input " + std::to_string(i));
      }
    }
    if (b["method"]) {
      d.bound_method = rd.text(b["method"], bp + ".method");
      if (d.bound_method != "saturation" && d.bound_method != "dummy") {
        rd.fail(bp + ".method",
                "must be 'saturation' or 'dummy', got " + Reader::describe(b["method"]));
      }
    }
    if (b["r_slack"])
      d.bounds.r_slack = rd.range(b["r_slack"], bp + ".r_slack", 0.0, 1e3, "", true);
    if (b["dummy_floor"]) d.bounds.dummy_floor = rd.openUnit(b["dummy_floor"], bp + ".dummy_floor");
    if (b["update_margin"]) {
      d.bounds.update_margin = rd.range(b["update_margin"], bp + ".update_margin", 0.0, 1.0, "");
    }
    if (b["knee"]) d.saturation_knee = rd.openUnit(b["knee"], bp + ".knee");
  }
  const YAML::Node ts = n["targets"];
  if (!ts.IsSequence() || ts.size() == 0) {
    rd.fail(p + ".targets", "must be a non-empty list of {t, state}, got " + Reader::describe(ts));
  }
  for (std::size_t k = 0; k < ts.size(); ++k) {
    const std::string tp = p + ".targets[" + std::to_string(k) + "]";
    rd.keys(ts[k], tp, {"t", "state"}, {"t", "state"});
    TargetChange tc;
    tc.t = rd.range(ts[k]["t"], tp + ".t", 0.0, 86400.0, "s");
    tc.state = readState(rd, ts[k]["state"], tp + ".state");
    if (k == 0 && tc.t != 0.0)
      rd.fail(tp + ".t", "the first target must start at 0, got " + Reader::describe(ts[k]["t"]));
    if (k > 0 && !(tc.t > d.targets.back().t)) {
      rd.fail(tp + ".t", "targets must be in increasing time, got " + Reader::describe(ts[k]["t"]));
    }
    d.targets.push_back(tc);
  }
  return d;
}

ArenaSettings readArena(const Reader& rd, const YAML::Node& n) {
  rd.keys(n, "arena", {"min", "max", "margin", "wall_weight"}, {});
  ArenaSettings a;
  if (n["min"]) a.min = rd.fixedIn<3>(n["min"], "arena.min", -1e4, 1e4, "m");
  if (n["max"]) a.max = rd.fixedIn<3>(n["max"], "arena.max", -1e4, 1e4, "m");
  if (n["margin"]) a.margin = rd.range(n["margin"], "arena.margin", 0.0, 10.0, "m");
  if (n["wall_weight"])
    a.wall_weight = rd.range(n["wall_weight"], "arena.wall_weight", 0.0, 1e6, "", true);
  return a;
}

std::string shortNumber(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

/// The keys of a scenario into sc (parseScenario validates it after).
void readScenario(const Reader& rd, const YAML::Node& root, Scenario& sc);
}  // namespace

LargestFrames largestFrames(const std::vector<DroneSpec>& drones) {
  LargestFrames f;
  const int n = static_cast<int>(drones.size());
  for (int i = 0; i < n; ++i) {
    if (f.big < 0 || drones[i].radius > drones[f.big].radius) f.big = i;
  }
  for (int i = 0; i < n; ++i) {
    if (i != f.big && (f.second < 0 || drones[i].radius > drones[f.second].radius)) f.second = i;
  }
  if (f.second >= 0) f.reach = drones[f.big].radius + drones[f.second].radius;
  return f;
}

std::string LargestFrames::describe(const std::vector<DroneSpec>& drones) const {
  if (second < 0) return "one drone";
  char f[160];
  std::snprintf(f, sizeof f, "drones %d and %d (radius %g + %g = %g m)", drones[big].id,
                drones[second].id, drones[big].radius, drones[second].radius, reach);
  return f;
}

double holdingSpacing(const SigmoidParams& pair, double q) {
  if (!(q > 0.0)) return std::numeric_limits<double>::infinity();
  const double pull = 2.0 * q * 0.05;  // half of kArrivalRadius (runner.hpp)
  // The push rises from 0 at r = 0 to a peak near d and then falls monotonically: march out from
  // d to where it stays below the pull (steps of d / 1000; far enough for any valid a, b, d).
  const double step = pair.d * 1e-3;
  for (double r = pair.d; r < 100.0 * pair.d; r += step) {
    double s = 0.0, one_minus = 0.0;
    logisticOfSquaredDistance(pair.a, pair.d, r * r, &s, &one_minus);
    if (2.0 * pair.a * pair.b * r * s * one_minus < pull) return r;
  }
  return 100.0 * pair.d;
}

void ArenaSettings::intersect(const Vec3& lo, const Vec3& hi, const std::string& owner) {
  for (int a = 0; a < 3; ++a) {
    if (lo[a] > min[a]) {
      min[a] = lo[a];
      face_owner[a] = owner;
    }
    if (hi[a] < max[a]) {
      max[a] = hi[a];
      face_owner[3 + a] = owner;
    }
  }
}

bool insideArena(const ArenaSettings& arena, const Vec3& p, double margin, char* why,
                 std::size_t why_size) {
  static const char* const kAxis[3] = {"x", "y", "z"};
  for (int a = 0; a < 3; ++a) {
    for (int side = 0; side < 2; ++side) {
      const double wall = side == 0 ? arena.min[a] : arena.max[a];
      const double limit = side == 0 ? wall + margin : wall - margin;
      const bool out = side == 0 ? !(p[a] >= limit) : !(p[a] <= limit);
      if (!out) continue;
      const char* owner = arena.face_owner[side * 3 + a].c_str();
      char face[64];
      if (a == 2) {
        std::snprintf(face, sizeof face, "%s the %s %s", side == 0 ? "below" : "above", owner,
                      side == 0 ? "floor" : "ceiling");
      } else {
        std::snprintf(face, sizeof face, "beyond %s %s %s", owner, side == 0 ? "min" : "max",
                      kAxis[a]);
      }
      if (margin > 0.0) {
        // "arena.min z" names the key; a map's volume is one list, "map volume min z".
        const char* sep = std::strcmp(owner, "arena") == 0 ? "." : " ";
        std::snprintf(why, why_size, "%s = %g %s %g (%s%s%s %s %g %c margin %g)", kAxis[a], p[a],
                      face, limit, owner, sep, side == 0 ? "min" : "max", kAxis[a], wall,
                      side == 0 ? '+' : '-', margin);
      } else {
        std::snprintf(why, why_size, "%s = %g %s %g", kAxis[a], p[a], face, limit);
      }
      return false;
    }
  }
  if (why_size > 0) why[0] = '\0';
  return true;
}

DroneModelPtr DroneModelSpec::create() const {
  return DroneModelRegistry::instance().create(type, parameters);
}

const Vec6& DroneSpec::targetAt(double t) const {
  std::size_t k = 0;
  while (k + 1 < targets.size() && targets[k + 1].t <= t + 1e-9) ++k;
  return targets[k].state;
}

void Scenario::validate() {
  const std::string src = source.empty() ? "scenario" : source;
  try {
    solver.validate();
  } catch (const std::invalid_argument& e) {
    throw ConfigError(src + ": solver: " + e.what());
  }
  if (drones.empty()) throw ConfigError(src + ": drones: at least one drone is required");
  // The OCP's size, before anything is built: drones x (their model's states + 4 inputs) and 6
  // states per obstacle, x stages, x the solver's per-stage vectors and GMRES bases.
  int nx = 6 * static_cast<int>(obstacles.size()), cache = 0, nx_min = 1 << 30, nx_max = 0;
  for (std::size_t i = 0; i < drones.size(); ++i) {
    DroneModelPtr m;
    try {
      m = drones[i].model.create();
    } catch (const std::invalid_argument& e) {
      throw ConfigError(src + ": drones[" + std::to_string(i) + "].model: " + e.what());
    }
    nx += m->nx();
    cache += m->dataSize();
    nx_min = std::min(nx_min, m->nx());
    nx_max = std::max(nx_max, m->nx());
  }
  const int nu = 4 * static_cast<int>(drones.size());
  const double bytes = estimatedSolverBytes(nx, nu, cache, solver);
  if (bytes > kMaxSolverBytes) {
    const std::string states = nx_min == nx_max
                                   ? std::to_string(nx_min)
                                   : std::to_string(nx_min) + "-" + std::to_string(nx_max);
    char msg[320];
    std::snprintf(msg, sizeof msg,
                  ": solver: the OCP would need about %.0f MiB (%zu drones x (%s states + 4 "
                  "inputs), %zu obstacles, %d stages, kmax %d, init_kmax %d), more than the "
                  "limit of %.0f MiB",
                  bytes / 1048576.0, drones.size(), states.c_str(), obstacles.size(), solver.stages,
                  solver.kmax, solver.init_kmax, kMaxSolverBytes / 1048576.0);
    throw ConfigError(src + msg);
  }
  std::set<int> ids;
  for (std::size_t i = 0; i < drones.size(); ++i) {
    if (!ids.insert(drones[i].id).second) {
      throw ConfigError(src + ": drones[" + std::to_string(i) + "].id: duplicate drone id " +
                        std::to_string(drones[i].id));
    }
  }
  try {
    pair_avoidance.sigmoid.validate();
  } catch (const std::invalid_argument& e) {
    throw ConfigError(src + ": pair_avoidance: " + e.what());
  }
  if (!(pair_avoidance.lateral_bias >= 0.0) || !(pair_avoidance.pruning_slack >= 0.0) ||
      !(pair_avoidance.approach_distance >= 0.0)) {
    throw ConfigError(
        src + ": pair_avoidance: lateral_bias, pruning_slack and approach_distance must be >= 0");
  }
  // Keep-outs against the frames (DroneSpec::radius): a keep-out the frames would touch within
  // is a collision the controller was told is fine.
  const LargestFrames frames = largestFrames(drones);
  char msg[320];
  if (frames.second >= 0) {
    const double reach = frames.reach;
    if (pair_avoidance.sigmoid.d < reach) {
      std::snprintf(msg, sizeof msg,
                    "%g m is less than %s: their frames touch before the "
                    "keep-out (smaller frames: drones[].radius)",
                    pair_avoidance.sigmoid.d, frames.describe(drones).c_str());
      throw ConfigError(src + ": pair_avoidance.d: " + msg);
    }
    if (failsafe.min_separation >= 0.0 && failsafe.min_separation < reach) {
      std::snprintf(msg, sizeof msg, "%g m is less than %s: braking paths that far apart touch",
                    failsafe.min_separation, frames.describe(drones).c_str());
      throw ConfigError(src + ": failsafe.min_separation: " + msg);
    }
    // Half the pair keep-out, but never closer than two frames.
    if (failsafe.min_separation < 0.0)
      failsafe.min_separation = std::max(0.5 * pair_avoidance.sigmoid.d, reach);
  }
  for (std::size_t k = 0; k < obstacles.size(); ++k) {
    const DroneSpec& big = drones[frames.big];
    if (obstacles[k].sigmoid.d < big.radius) {
      std::snprintf(msg, sizeof msg,
                    "%g m is less than drone %d's radius %g m: its frame reaches the obstacle "
                    "before the keep-out",
                    obstacles[k].sigmoid.d, big.id, big.radius);
      throw ConfigError(src + ": obstacles[" + std::to_string(k) + "].sigmoid.d: " + msg);
    }
  }
  if (failsafe.min_separation < 0.0) failsafe.min_separation = 0.5 * pair_avoidance.sigmoid.d;
  try {
    failsafe.validate();
  } catch (const std::invalid_argument& e) {
    throw ConfigError(src + ": failsafe: " + e.what());
  }
  // Drones starting inside each other's keep-out distance are pushed apart by the first updates:
  // allowed (drones parked close on the ground), but rarely meant.
  warnings.clear();
  // More threads than cores: they take turns at every barrier of a roll-out, slower than fewer.
  const unsigned cores = std::thread::hardware_concurrency();
  if (cores > 0 && static_cast<unsigned>(solver.threads) > cores) {
    warnings.push_back(src + ": solver.threads = " + std::to_string(solver.threads) +
                       " is more than this machine's " + std::to_string(cores) +
                       " cores: an update is slower than with " + std::to_string(cores));
  }
  const double keep_out = pair_avoidance.sigmoid.d;
  for (std::size_t i = 0; i < drones.size(); ++i) {
    for (std::size_t j = i + 1; j < drones.size(); ++j) {
      const double dist =
          (drones[i].initial_state.head<3>() - drones[j].initial_state.head<3>()).norm();
      if (dist < keep_out) {
        char msg[256];
        std::snprintf(msg, sizeof msg,
                      "drones %d and %d start %.3f m apart, inside the keep-out distance "
                      "pair_avoidance.d = %.3f m",
                      drones[i].id, drones[j].id, dist, keep_out);
        warnings.push_back(src + ": " + msg);
      }
    }
  }
  // Targets of a fleet held at the same time closer than the spacing that holds: the pair
  // sigmoid still pushes there, and parked drones settle off their targets.
  std::size_t close_pairs = 0;
  // Per drone (its own weights); a pair needs the larger, that of the weaker pull.
  std::vector<double> holding(drones.size());
  for (std::size_t i = 0; i < drones.size() && drones.size() > 1; ++i)
    holding[i] = holdingSpacing(pair_avoidance.sigmoid, drones[i].q.head<3>().minCoeff());
  for (std::size_t i = 0; i < drones.size(); ++i) {
    for (std::size_t j = i + 1; j < drones.size(); ++j) {
      const double spacing = std::max(holding[i], holding[j]);
      const auto& ti = drones[i].targets;
      const auto& tj = drones[j].targets;
      bool reported = false;
      for (std::size_t ki = 0; ki < ti.size() && !reported; ++ki) {
        const double ei = ki + 1 < ti.size() ? ti[ki + 1].t : duration;
        for (std::size_t kj = 0; kj < tj.size() && !reported; ++kj) {
          const double ej = kj + 1 < tj.size() ? tj[kj + 1].t : duration;
          const double from = std::max(ti[ki].t, tj[kj].t);
          if (!(from < std::min(ei, ej))) continue;  // not held at the same time
          const double dist = (ti[ki].state.head<3>() - tj[kj].state.head<3>()).norm();
          if (!(dist < spacing)) continue;
          reported = true;
          if (++close_pairs > kMaxSpacingWarnings) continue;
          char msg[400];
          std::snprintf(msg, sizeof msg,
                        "drones %d and %d have targets %.3f m apart from t = %.4g s "
                        "(drones[%zu].targets[%zu], drones[%zu].targets[%zu]), closer than the "
                        "%.3f m at which parked drones still arrive (pair_avoidance a = %.3g, "
                        "b = %.3g, d = %.3g m): they will likely stop short; park drones "
                        "%.3g d = %.3g m apart",
                        drones[i].id, drones[j].id, dist, from, i, ki, j, kj, spacing,
                        pair_avoidance.sigmoid.a, pair_avoidance.sigmoid.b, keep_out,
                        kFleetTargetSpacing, kFleetTargetSpacing * keep_out);
          warnings.push_back(src + ": " + msg);
        }
      }
    }
  }
  if (close_pairs > kMaxSpacingWarnings) {
    warnings.push_back(src + ": " + std::to_string(close_pairs - kMaxSpacingWarnings) +
                       " more pairs of drones have targets closer than they can park");
  }
  // The arena: a box with room inside its margin, and every start and target in that room.
  static const char* const kAxis[3] = {"x", "y", "z"};
  for (int a = 0; a < 3; ++a) {
    const std::string axis = kAxis[a];
    if (!(std::isfinite(arena.min[a]) && std::isfinite(arena.max[a]))) {
      throw ConfigError(src + ": arena: min and max must be finite, got " + axis + " in [" +
                        shortNumber(arena.min[a]) + ", " + shortNumber(arena.max[a]) + "]");
    }
    if (!(arena.min[a] < arena.max[a])) {
      const bool mapped = arena.face_owner[a] != "arena" || arena.face_owner[3 + a] != "arena";
      throw ConfigError(src + ": arena.min[" + std::to_string(a) + "]: must be below arena.max[" +
                        std::to_string(a) + "] (" + shortNumber(arena.max[a]) + "), got " +
                        shortNumber(arena.min[a]) +
                        (mapped ? " (the arena intersected with the map volume)" : ""));
    }
  }
  if (!(std::isfinite(arena.margin) && arena.margin >= 0.0)) {
    throw ConfigError(src + ": arena.margin: must be >= 0, got " + shortNumber(arena.margin));
  }
  for (int a = 0; a < 3; ++a) {
    if (!(2.0 * arena.margin < arena.max[a] - arena.min[a])) {
      throw ConfigError(src + ": arena.margin: must be below half the arena's extent in " +
                        kAxis[a] + " (" + shortNumber(0.5 * (arena.max[a] - arena.min[a])) +
                        "), got " + shortNumber(arena.margin));
    }
  }
  if (!(std::isfinite(arena.wall_weight) && arena.wall_weight > 0.0)) {
    throw ConfigError(src + ": arena.wall_weight: must be > 0, got " +
                      shortNumber(arena.wall_weight));
  }
  char why[160];
  for (std::size_t i = 0; i < drones.size(); ++i) {
    const std::string dp = "drones[" + std::to_string(i) + "]";
    if (!insideArena(arena, drones[i].initial_state.head<3>(), arena.margin, why, sizeof why))
      throw ConfigError(src + ": " + dp + ".initial_state: " + why);
    for (std::size_t k = 0; k < drones[i].targets.size(); ++k) {
      if (!insideArena(arena, drones[i].targets[k].state.head<3>(), arena.margin, why,
                       sizeof why)) {
        throw ConfigError(src + ": " + dp + ".targets[" + std::to_string(k) + "]: " + why);
      }
    }
  }
  const double ratio = solver.sampling_period / plant.step;
  if (std::abs(ratio - std::round(ratio)) > 1e-9 * ratio || ratio < 1.0) {
    throw ConfigError(src + ": plant.step: must divide solver.sampling_period (" +
                      std::to_string(solver.sampling_period) + "), got " +
                      std::to_string(plant.step));
  }
  if (!(duration >= solver.sampling_period)) {
    throw ConfigError(src + ": duration: must be at least one sampling period, got " +
                      std::to_string(duration));
  }
}

Scenario parseScenario(const std::string& yaml_text, const std::string& source) {
  Reader rd(source);
  YAML::Node root;
  try {
    root = YAML::Load(yaml_text);
  } catch (const YAML::Exception& e) {
    throw ConfigError(source + ": not valid YAML: " + e.what());
  }
  const std::string duplicate = findDuplicateKey(root);
  if (!duplicate.empty()) throw ConfigError(source + ": " + duplicate);
  // "service" (DDS settings) and "map" belong to the layers above and are read there.
  rd.keys(root, "",
          {"name", "duration", "solver", "drones", "obstacles", "pair_avoidance", "plant", "arena",
           "failsafe", "service", "map"},
          {"name", "duration", "drones"});
  Scenario sc;
  sc.source = source;
  try {
    readScenario(rd, root, sc);
  } catch (const YAML::Exception& e) {  // a node of a shape the reader did not foresee
    throw ConfigError(source + ": line " + std::to_string(e.mark.line + 1) + ": " + e.msg);
  }
  sc.validate();
  return sc;
}

namespace {
void readScenario(const Reader& rd, const YAML::Node& root, Scenario& sc) {
  sc.name = rd.text(root["name"], "name");
  sc.duration = rd.range(root["duration"], "duration", 0.0, 86400.0, "s", true);
  if (root["solver"]) sc.solver = readSolver(rd, root["solver"]);
  const YAML::Node ds = root["drones"];
  if (!ds.IsSequence() || ds.size() == 0) {
    rd.fail("drones", "must be a non-empty list of drones, got " + Reader::describe(ds));
  }
  for (std::size_t i = 0; i < ds.size(); ++i) {
    sc.drones.push_back(readDrone(rd, ds[i], "drones[" + std::to_string(i) + "]"));
  }
  if (const YAML::Node os = root["obstacles"]) {
    if (!os.IsSequence()) rd.fail("obstacles", "must be a list, got " + Reader::describe(os));
    for (std::size_t i = 0; i < os.size(); ++i) {
      const std::string op = "obstacles[" + std::to_string(i) + "]";
      rd.keys(os[i], op, {"position", "velocity", "sigmoid"}, {"position"});
      ObstacleSpec o;
      o.position = rd.fixedIn<3>(os[i]["position"], op + ".position", -1e4, 1e4, "m");
      if (os[i]["velocity"])
        o.velocity = rd.fixedIn<3>(os[i]["velocity"], op + ".velocity", -100.0, 100.0, "m/s");
      if (os[i]["sigmoid"]) o.sigmoid = readSigmoid(rd, os[i]["sigmoid"], op + ".sigmoid");
      sc.obstacles.push_back(o);
    }
  }
  if (const YAML::Node pa = root["pair_avoidance"]) {
    rd.keys(pa, "pair_avoidance",
            {"a", "b", "d", "lateral_bias", "pruning", "pruning_slack", "approach_distance"}, {});
    sc.pair_avoidance.sigmoid = readSigmoidFields(rd, pa, "pair_avoidance");
    if (pa["lateral_bias"]) {
      sc.pair_avoidance.lateral_bias =
          rd.range(pa["lateral_bias"], "pair_avoidance.lateral_bias", 0.0, 1e3, "");
    }
    if (pa["approach_distance"]) {
      sc.pair_avoidance.approach_distance =
          rd.range(pa["approach_distance"], "pair_avoidance.approach_distance", 0.0, 1e3, "m");
    }
    if (pa["pruning"])
      sc.pair_avoidance.pruning = rd.boolean(pa["pruning"], "pair_avoidance.pruning");
    if (pa["pruning_slack"]) {
      sc.pair_avoidance.pruning_slack =
          rd.range(pa["pruning_slack"], "pair_avoidance.pruning_slack", 0.0, 100.0, "m");
    }
  }
  if (const YAML::Node pl = root["plant"]) {
    rd.keys(pl, "plant", {"model", "lag_z", "lag_psi", "noise_std", "seed", "step"}, {});
    if (pl["model"]) {
      sc.plant.has_model = true;
      sc.plant.model = readPlantModel(rd, pl["model"], "plant.model");
    }
    if (pl["lag_z"]) sc.plant.lag_z = rd.range(pl["lag_z"], "plant.lag_z", 0.0, 10.0, "s");
    if (pl["lag_psi"]) sc.plant.lag_psi = rd.range(pl["lag_psi"], "plant.lag_psi", 0.0, 10.0, "s");
    if (pl["noise_std"])
      sc.plant.noise_std = rd.fixedIn<6>(pl["noise_std"], "plant.noise_std", 0.0, 10.0, "");
    if (pl["seed"])
      sc.plant.seed = static_cast<unsigned>(rd.integerIn(pl["seed"], "plant.seed", 0, 2147483647));
    if (pl["step"]) sc.plant.step = rd.range(pl["step"], "plant.step", 1e-5, 0.1, "s");
  }
  if (const YAML::Node fs = root["failsafe"]) {
    rd.keys(fs, "failsafe",
            {"hover_time_constant", "command_hold", "min_separation", "braking_check"}, {});
    FailsafeSettings& f = sc.failsafe;
    if (fs["hover_time_constant"]) {
      f.hover_time_constant =
          rd.range(fs["hover_time_constant"], "failsafe.hover_time_constant", 0.0, 10.0, "s", true);
    }
    if (fs["command_hold"]) {
      f.command_hold = rd.range(fs["command_hold"], "failsafe.command_hold", 0.0, 5.0, "s");
    }
    if (fs["min_separation"])
      f.min_separation = rd.range(fs["min_separation"], "failsafe.min_separation", 0.0, 50.0, "m");
    if (fs["braking_check"])
      f.braking_check = rd.boolean(fs["braking_check"], "failsafe.braking_check");
  }
  if (root["arena"]) sc.arena = readArena(rd, root["arena"]);
}
}  // namespace

Scenario loadScenario(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ConfigError(path + ": cannot open the scenario file");
  std::stringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw ConfigError(path + ": read error");
  return parseScenario(ss.str(), path);
}

}  // namespace fleetmpc
