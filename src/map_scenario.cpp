#include "map_scenario.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "fleetmpc/mapping/map_avoidance_cost.hpp"
#include "fleetmpc/mapping/map_spec.hpp"

namespace fleetmpc {
namespace {

[[noreturn]] void fail(const std::string& file, const std::string& key, const std::string& fault) {
  throw ConfigError(file + ": map." + key + ": " + fault);
}

std::string describe(const YAML::Node& n) {
  if (!n) return "nothing";
  if (n.IsScalar()) return "'" + n.Scalar() + "'";
  std::ostringstream s;
  s << n;
  return "'" + s.str() + "'";
}

double number(const std::string& file, const YAML::Node& n, const std::string& key) {
  double v = 0.0;
  if (!n.IsScalar() || !YAML::convert<double>::decode(n, v) || !std::isfinite(v)) {
    fail(file, key, "must be a finite number, got " + describe(n));
  }
  return v;
}

double positive(const std::string& file, const YAML::Node& n, const std::string& key) {
  const double v = number(file, n, key);
  if (!(v > 0.0)) fail(file, key, "must be > 0, got " + describe(n));
  return v;
}

/// In (lo, hi] UNIT: the scenario's sigmoid ranges (docs/config.md).
double inRange(const std::string& file, const YAML::Node& n, const std::string& key, double hi,
               const char* range_text) {
  const double v = positive(file, n, key);
  if (v > hi) fail(file, key, std::string("must be in ") + range_text + ", got " + describe(n));
  return v;
}

}  // namespace

std::optional<ScenarioMap> loadScenarioMap(const std::string& scenario_path) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(scenario_path);
  } catch (const YAML::Exception& e) {
    throw ConfigError(scenario_path + ": not valid YAML: " + e.what());
  }
  const YAML::Node m = root["map"];
  if (!m) return std::nullopt;
  const std::string& f = scenario_path;
  if (!m.IsMap()) fail(f, "", "must be a map of settings, got " + describe(m));
  for (const auto& kv : m) {
    const std::string k = kv.first.Scalar();
    if (k != "file" && k != "spec" && k != "unknown" && k != "volume" && k != "max_distance" &&
        k != "sigmoid") {
      fail(f, k, "unknown key (allowed: file, spec, unknown, volume, max_distance, sigmoid)");
    }
  }
  if (!!m["file"] == !!m["spec"]) fail(f, "file", "give exactly one of map.file and map.spec");
  const std::filesystem::path base = std::filesystem::path(scenario_path).parent_path();
  auto resolve = [&](const char* key) {
    if (!m[key].IsScalar()) fail(f, key, "must be a path, got " + describe(m[key]));
    return (base / m[key].Scalar()).lexically_normal().string();
  };
  DistanceFieldSettings settings;
  if (const YAML::Node u = m["unknown"]) {
    const std::string v = u.IsScalar() ? u.Scalar() : "";
    if (v == "occupied") {
      settings.unknown = UnknownSpace::kOccupied;
    } else if (v == "free") {
      settings.unknown = UnknownSpace::kFree;
    } else {
      fail(f, "unknown", "must be 'occupied' or 'free', got " + describe(u));
    }
  }
  if (const YAML::Node v = m["volume"]) {
    if (!v.IsSequence() || v.size() != 6) {
      fail(f, "volume", "must be [xmin, ymin, zmin, xmax, ymax, zmax], got " + describe(v));
    }
    Box3 box;
    for (int i = 0; i < 3; ++i) {
      box.min[i] = number(f, v[i], "volume[" + std::to_string(i) + "]");
      box.max[i] = number(f, v[i + 3], "volume[" + std::to_string(i + 3) + "]");
      if (!(box.min[i] < box.max[i])) fail(f, "volume", "needs min < max on every axis");
    }
    settings.arena = box;
  }
  if (m["max_distance"]) {
    settings.max_distance = inRange(f, m["max_distance"], "max_distance", 50.0, "(0, 50] m");
  }
  ScenarioMap out;
  if (const YAML::Node s = m["sigmoid"]) {
    if (!s.IsMap()) fail(f, "sigmoid", "must be {a, b, d}, got " + describe(s));
    for (const auto& kv : s) {
      const std::string k = kv.first.Scalar();
      if (k != "a" && k != "b" && k != "d")
        fail(f, "sigmoid." + k, "unknown key (allowed: a, b, d)");
    }
    if (s["a"]) out.sigmoid.a = inRange(f, s["a"], "sigmoid.a", 1e3, "(0, 1000] 1/m^2");
    if (s["b"]) out.sigmoid.b = inRange(f, s["b"], "sigmoid.b", 1e4, "(0, 10000]");
    if (s["d"]) out.sigmoid.d = inRange(f, s["d"], "sigmoid.d", 50.0, "(0, 50] m");
  }
  std::shared_ptr<OccupancyMap> map;
  if (m["file"]) {
    out.source = resolve("file");
    // Named with the key that points there: a map that is not shipped is the usual reason.
    std::error_code ec;
    if (!std::filesystem::exists(out.source, ec)) {
      fail(f, "file",
           "the map '" + out.source +
               "' does not exist (the path is relative to the scenario file)");
    }
    map = std::make_shared<OccupancyMap>(OccupancyMap::load(out.source));
  } else {
    out.source = resolve("spec");
    map = std::make_shared<OccupancyMap>(makeMap(loadMapSpec(out.source), out.source));
  }
  out.map = map;
  out.field = std::make_shared<DistanceField>(*map, settings);
  // Fails early, with the reason, if the field is too short for the sigmoid.
  try {
    MapAvoidanceCost check(0, out.field, out.sigmoid);
  } catch (const std::invalid_argument& e) {
    fail(f, "max_distance", e.what());
  }
  return out;
}

int writeMapSlice(const ScenarioMap& m, const RunResult& run, const std::string& dir) {
  if (run.rows.empty()) return 0;
  double zlo = run.rows.front().state[2], zhi = zlo;
  for (const TrajectoryRow& row : run.rows) {
    zlo = std::min(zlo, row.state[2]);
    zhi = std::max(zhi, row.state[2]);
  }
  const double h = m.map->resolution();
  const Box3& v = m.field->requestedVolume();
  // The band the drones flew through, at voxel steps; a column is drawn if any voxel is occupied.
  std::string csv = "x,y\n";
  char line[64];
  int cells = 0;
  for (double x = v.min[0] + 0.5 * h; x < v.max[0]; x += h) {
    for (double y = v.min[1] + 0.5 * h; y < v.max[1]; y += h) {
      for (double z = zlo; z <= zhi + 1e-9; z += h) {
        if (m.map->occupancyAt(Vec3(x, y, z)) == Occupancy::kOccupied) {
          std::snprintf(line, sizeof line, "%.4f,%.4f\n", x, y);
          csv += line;
          ++cells;
          break;
        }
      }
    }
  }
  const std::filesystem::path path = std::filesystem::path(dir) / "map_slice.csv";
  const std::filesystem::path tmp = path.string() + ".partial";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out << csv;
    if (!out) throw std::runtime_error(tmp.string() + ": write failed");
  }
  std::filesystem::rename(tmp, path);
  return cells;
}

void restrictArenaToMap(const ScenarioMap& map, Scenario* scenario) {
  const Box3& volume = map.field->requestedVolume();
  scenario->arena.intersect(volume.min, volume.max, "map volume");
  scenario->validate();
}

void addMapToRun(const ScenarioMap& m, RunOptions* options) {
  const auto field = m.field;
  const auto map = m.map;
  const SigmoidParams sigmoid = m.sigmoid;
  // One term over all drones: their field queries and exponentials go four at a time.
  options->drone_costs.push_back([field, sigmoid](const std::vector<int>& drone_x_offsets) {
    return std::vector<CostTermPtr>{
        std::make_shared<MapAvoidanceCost>(drone_x_offsets, field, sigmoid)};
  });
  options->probes.push_back({"min_map_distance_m",
                             [field](const Vec3& p) { return field->distance(p); },
                             PositionProbe::Reduce::kMin});
  options->probes.push_back(
      {"inside_occupied",
       [map](const Vec3& p) { return map->occupancyAt(p) == Occupancy::kOccupied ? 1.0 : 0.0; },
       PositionProbe::Reduce::kSum});
}

}  // namespace fleetmpc
