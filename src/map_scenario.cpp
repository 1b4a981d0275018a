#include "map_scenario.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "fleetmpc/fleet/plan_check.hpp"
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
        k != "sigmoid" && k != "planner" && k != "plan_check_tolerance") {
      fail(f, k,
           "unknown key (allowed: file, spec, unknown, volume, max_distance, sigmoid, planner, "
           "plan_check_tolerance)");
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
  if (const YAML::Node p = m["planner"]) {
    if (!p.IsMap())
      fail(f, "planner", "must be {enabled, margin, cell, lookahead}, got " + describe(p));
    for (const auto& kv : p) {
      const std::string k = kv.first.Scalar();
      if (k != "enabled" && k != "margin" && k != "cell" && k != "lookahead")
        fail(f, "planner." + k, "unknown key (allowed: enabled, margin, cell, lookahead)");
    }
    if (const YAML::Node e = p["enabled"]) {
      if (!e.IsScalar() || !YAML::convert<bool>::decode(e, out.plan_paths))
        fail(f, "planner.enabled", "must be true or false, got " + describe(e));
    }
    if (p["margin"])
      out.planner_settings.margin = inRange(f, p["margin"], "planner.margin", 10.0, "(0, 10] m");
    if (p["cell"])
      out.planner_settings.cell = inRange(f, p["cell"], "planner.cell", 10.0, "(0, 10] m");
    if (p["lookahead"]) out.lookahead = number(f, p["lookahead"], "planner.lookahead");
    if (!(out.lookahead >= 0.0 && out.lookahead <= 100.0))
      fail(f, "planner.lookahead", "must be in [0, 100] m, got " + describe(p["lookahead"]));
  }
  if (const YAML::Node t = m["plan_check_tolerance"]) {
    out.plan_check_tolerance = number(f, t, "plan_check_tolerance");
    if (!(out.plan_check_tolerance >= 0.0 && out.plan_check_tolerance <= 10.0))
      fail(f, "plan_check_tolerance", "must be in [0, 10] m, got " + describe(t));
  }
  out.planner_settings.keep_out = out.sigmoid.d;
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

double holdClearance(const SigmoidParams& sg, const Scenario& sc) {
  // At rest at the target x* the horizon's cost is T (q e^2 + S(r)) + qf e^2 for an offset e; it
  // settles where T 2 q e + 2 qf e = T S'(r) (S the map sigmoid, eq. 13, of the clearance r). The
  // target is held within half the arrival radius where S'(r) <= (2 q + 2 qf / T) r_arrival / 2.
  double k = std::numeric_limits<double>::infinity();
  for (const DroneSpec& d : sc.drones) {
    for (int a = 0; a < 3; ++a) k = std::min(k, 2.0 * d.q[a] + 2.0 * d.qf[a] / sc.solver.horizon);
  }
  if (!std::isfinite(k) || k <= 0.0) return sg.d;
  const double allowed = k * 0.5 * kArrivalRadius;
  auto slope = [&](double r) {
    const double e = std::exp(-sg.a * (sg.d * sg.d - r * r));
    const double s = 1.0 / (1.0 + e);
    return 2.0 * r * sg.a * sg.b * s * (1.0 - s);
  };
  double r = sg.d;
  while (slope(r) > allowed && r < sg.d + 50.0) r += 0.005;
  return r;
}

void buildPlanner(ScenarioMap* map, const Scenario& scenario) {
  // The plan check lets a prediction dip plan_check_tolerance into the keep-out: the frame must
  // still clear the map there.
  for (const DroneSpec& d : scenario.drones) {
    if (map->sigmoid.d - map->plan_check_tolerance < d.radius) {
      char why[240];
      std::snprintf(why, sizeof why,
                    "%g m less plan_check_tolerance %g m is less than drone %d's radius %g m: its "
                    "frame touches the map within the keep-out (smaller frames: drones[].radius)",
                    map->sigmoid.d, map->plan_check_tolerance, d.id, d.radius);
      fail(scenario.source, "sigmoid.d", why);
    }
  }
  // The same for two drones: the pair part brakes only below the pair keep-out less the
  // tolerance, where the two largest frames must not touch yet.
  const LargestFrames frames = largestFrames(scenario.drones);
  const double pair_d = scenario.pair_avoidance.sigmoid.d;
  if (frames.second >= 0 && pair_d - map->plan_check_tolerance < frames.reach) {
    char why[320];
    std::snprintf(why, sizeof why,
                  "%g m less map.plan_check_tolerance %g m is less than %s: the plan check "
                  "would let their frames touch (smaller frames: drones[].radius)",
                  pair_d, map->plan_check_tolerance, frames.describe(scenario.drones).c_str());
    throw ConfigError(scenario.source + ": pair_avoidance.d: " + why);
  }
  map->planner_settings.hold_clearance = holdClearance(map->sigmoid, scenario);
  Box3 box;
  box.min = scenario.arena.innerMin();
  box.max = scenario.arena.innerMax();
  try {
    map->planner = std::make_shared<PathPlanner>(map->map, map->field, box, map->planner_settings);
  } catch (const std::invalid_argument& e) {
    fail(scenario.source, "planner", e.what());
  }
}

void checkScenarioPoints(const ScenarioMap& map, const Scenario& sc) {
  const PathPlanner& planner = *map.planner;
  char text[320];
  for (const DroneSpec& d : sc.drones) {
    const Vec3 start = d.initial_state.head<3>();
    const PointCheck c = planner.checkPoint(start);
    if (!c.ok()) {
      PathPlanner::describe(start, c, text, sizeof text);
      throw ConfigError(sc.source + ": drone " + std::to_string(d.id) + ": start " + text);
    }
    for (std::size_t k = 0; k < d.targets.size(); ++k) {
      const Vec3 p = d.targets[k].state.head<3>();
      const PointCheck t = planner.checkPoint(p, &start);
      if (t.ok()) continue;
      PathPlanner::describe(p, t, text, sizeof text);
      char where[64];
      std::snprintf(where, sizeof where, "target %zu (t = %g s) ", k, d.targets[k].t);
      throw ConfigError(sc.source + ": drone " + std::to_string(d.id) + ": " + where + text);
    }
  }
}

namespace {

// Per drone: the path it follows to its current target.
struct DronePath {
  bool has_goal = false;
  Vec3 goal = Vec3::Zero();
  PathTracker tracker;
  int blocked_updates = 0;
  double last_plan_t = -1e9;
  StallReplan stall;             ///< round parked drones
  Vec3 position = Vec3::Zero();  ///< last measured (the other drones' blockers)
  double speed = 0.0;
  Vec3 carrot = Vec3::Zero();  ///< the last one given (the way ahead)
  bool seen = false;
};

}  // namespace

StaticClearance mapClearance(const DistanceField& field) {
  StaticClearance c;
  c.field = &field;
  c.distance = [](const void* f, const Vec3& p) {
    return static_cast<const DistanceField*>(f)->distance(p);
  };
  return c;
}

std::shared_ptr<PlanningLog> addPlanningToRun(const ScenarioMap& m, const Scenario& sc,
                                              RunOptions* options) {
  auto log = std::make_shared<PlanningLog>();
  log->path_length.assign(sc.drones.size(), 0.0);
  const auto planner = m.planner;
  const auto field = m.field;
  const double keep_out = m.sigmoid.d;
  // The plan check (issue 18; PlanChecker, docs/safety.md): the predicted points, the segments
  // between them and the braking path of the command about to be flown outside the keep-out minus
  // the tolerance, and an update that converged; with a fleet the pairs too. A drone refused
  // brakes to hover.
  PlanCheckSettings pc;
  pc.stages = sc.solver.stages;
  pc.period = sc.solver.sampling_period;
  pc.map_below = keep_out - m.plan_check_tolerance;
  pc.pair_below = sc.drones.size() > 1 ? sc.pair_avoidance.sigmoid.d - m.plan_check_tolerance : 0.0;
  pc.failsafe = sc.failsafe;
  auto checker = std::make_shared<PlanChecker>(pc, mapClearance(*field));
  checker->reserve(static_cast<int>(sc.drones.size()));
  // The measured states of the update (the run hands them to track, not to plan_check).
  auto measured = std::make_shared<std::vector<Vec6>>(sc.drones.size(), Vec6::Zero());
  options->plan_check = [field, checker, measured](double, const FleetController& c,
                                                   const ControlOutput& out,
                                                   std::vector<char>* unsafe) {
    checker->check(c, *measured, out.commands, out.info.status == SolveStatus::kOk, unsafe);
  };
  if (!m.plan_paths) {
    options->track = [measured](int i, double, const Vec6& x, const Vec6& target) {
      (*measured)[i] = x;
      return target;
    };
    return log;
  }
  auto paths = std::make_shared<std::vector<DronePath>>(sc.drones.size());
  auto scratch = std::make_shared<PathSearchScratch>();
  const double lookahead = m.lookahead > 0.0 ? m.lookahead
                           : sc.pair_avoidance.approach_distance > 0.0
                               ? sc.pair_avoidance.approach_distance
                               : 1.5;
  // Re-plan after this many updates with the carrot blocked, at most once a second (hysteresis:
  // a drone brushed aside for an update does not throw its path away).
  constexpr int kBlockedUpdates = 3;
  constexpr double kReplanEvery = 1.0;
  // Round parked drones (issue 18, item 3): StallReplan (mapping/), as `serve` does.
  StallReplanSettings stall;
  stall.pair_keep_out = sc.drones.size() > 1 ? sc.pair_avoidance.sigmoid.d : 0.0;
  stall.margin = m.planner_settings.margin;
  stall.arrival_radius = kArrivalRadius;
  for (DronePath& d : *paths) d.stall = StallReplan(stall);
  auto others = std::make_shared<std::vector<NearbyDrone>>();
  others->reserve(sc.drones.size());
  std::vector<int> ids;
  for (const DroneSpec& d : sc.drones) ids.push_back(d.id);
  options->track = [=](int i, double t, const Vec6& x, const Vec6& target) -> Vec6 {
    std::vector<DronePath>& all = *paths;
    DronePath& d = all[i];
    (*measured)[i] = x;
    const Vec3 goal = target.head<3>();
    const Vec3 p = x.head<3>();
    d.position = p;
    d.speed = x.segment<2>(4).norm();  // [vx, vy] (x = [x, y, z, psi, vx, vy])
    d.seen = true;
    const bool new_goal = !d.has_goal || (goal - d.goal).norm() > 1e-9;
    const bool replan = !new_goal && d.tracker.active() && !d.stall.yielding() &&
                        d.blocked_updates >= kBlockedUpdates && t - d.last_plan_t >= kReplanEvery;
    // The others' positions: this update's for the drones before i, the previous update's after
    // it. A parked drone (at its goal, waiting off another's way, or without a path) on the way
    // is planned round; in a mutual stall the larger id waits off the other's path.
    std::vector<PathBlocker> blockers;
    StallAction action = StallAction::kNone;
    Vec3 wait = Vec3::Zero();
    if (!new_goal) {
      others->clear();
      for (std::size_t j = 0; j < all.size(); ++j) {
        const DronePath& o = all[j];
        if (static_cast<int>(j) == i || !o.seen) continue;
        const bool waiting = o.stall.yielding() && o.tracker.active() &&
                             (o.tracker.path().back() - o.position).norm() <= 2.0 * kArrivalRadius;
        NearbyDrone n;
        n.id = ids[j];
        n.position = o.position;
        n.speed = o.speed;
        n.parked =
            !o.tracker.active() || waiting || (o.goal - o.position).norm() <= 2.0 * kArrivalRadius;
        if (o.tracker.active()) {
          n.path = o.tracker.path().data();
          n.path_points = static_cast<int>(o.tracker.path().size());
        }
        others->push_back(n);
      }
      action = d.stall.update(t, d.last_plan_t, ids[i], p, d.speed, goal, d.carrot,
                              d.tracker.active(), others->data(), static_cast<int>(others->size()),
                              &blockers, planner.get(), &wait);
      if (replan && action == StallAction::kRound) action = StallAction::kNone;
      if (action == StallAction::kNone) blockers.clear();
    }
    if (action == StallAction::kYield) {
      // Waits off the other's way: a path to the wait point, round the other drone.
      std::vector<Vec3> path;
      PlanStats st;
      const bool ok = planner->plan(p, wait, blockers, scratch.get(), &path, &st);
      log->plan_seconds.push_back(st.seconds);
      ++log->yields;
      d.last_plan_t = t;
      if (ok) {
        d.tracker.setPath(std::move(path));
      } else {
        d.stall.endYield();  // no way there: it keeps its path (the try counted)
      }
      blockers.clear();
    }
    if (new_goal || replan || action == StallAction::kRound || action == StallAction::kResume) {
      const bool around_drones = action == StallAction::kRound;
      if (new_goal) d.stall.newTarget();
      if (around_drones) {
        d.stall.tried();
      } else {
        d.stall.planned();
      }
      d.has_goal = true;
      d.goal = goal;
      d.blocked_updates = 0;
      d.last_plan_t = t;
      std::vector<Vec3> path;
      PlanStats st;
      bool ok = planner->plan(p, goal, blockers, scratch.get(), &path, &st);
      if (!ok && around_drones) {
        // The parked drones close every way for now: keep the path and wait (counted as a try, so
        // that a closed way is not searched on every update).
        ++log->drone_replans;
        log->plan_seconds.push_back(st.seconds);
      } else if (ok) {
        log->plan_seconds.push_back(st.seconds);
        log->replans += replan || around_drones;
        log->drone_replans += around_drones;
        log->path_length[i] = st.length;
        d.tracker.setPath(std::move(path));
      } else {
        // Mid-flight the drone may be inside the keep-out (pushed by another): it tracks the
        // target itself, as without a planner, and tries again after kReplanEvery.
        ++log->failures;
        d.tracker.clear();
        d.has_goal = false;
        d.last_plan_t = t;
      }
    }
    if (!d.tracker.active()) return target;
    Vec6 tracked = target;
    const auto t0 = std::chrono::steady_clock::now();
    tracked.head<3>() = d.tracker.carrot(p, lookahead, *planner, keep_out);
    d.carrot = tracked.head<3>();
    log->track_seconds +=
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    ++log->track_calls;
    d.blocked_updates = d.tracker.blocked() ? d.blocked_updates + 1 : 0;
    if ((tracked.head<3>() - goal).norm() > 1e-9) tracked.tail<2>().setZero();  // en route
    return tracked;
  };
  return log;
}

int reportMapRun(const ScenarioMap& m, const Scenario& sc, const RunResult& r,
                 const PlanningLog* log, bool allow_fail) {
  int failed = 0;
  std::printf("  map %s: keep-out %.2f m\n", m.source.c_str(), m.sigmoid.d);
  for (const DroneSummary& d : r.drones) {
    double min_dist = 0.0, inside = 0.0;
    for (const auto& p : d.probes) {
      if (p.key == "min_map_distance_m") min_dist = p.value;
      if (p.key == "inside_occupied") inside = p.value;
    }
    const bool bad = inside > 0.0 || !d.arrived;
    failed += bad;
    std::printf(
        "    drone %d: min map distance %.3f m, inside occupied %.0f ms, %s, plan unsafe on %d "
        "updates%s\n",
        d.id, min_dist, inside * sc.plant.step * 1e3, d.arrived ? "arrived" : "did not arrive",
        d.plan_unsafe_updates, bad ? "  FAILED" : "");
  }
  if (log && !log->plan_seconds.empty()) {
    const Percentiles p = percentiles(log->plan_seconds);
    std::printf(
        "  paths: %zu planned (%d re-planned; %d tries round parked drones; %d waits off "
        "another's way; %d refused mid-flight), planning median %.1f ms, max %.1f ms\n",
        log->plan_seconds.size(), log->replans, log->drone_replans, log->yields, log->failures,
        p.median * 1e3, p.max * 1e3);
  }
  if (log && log->track_calls > 0) {
    std::printf("  carrot: %.2f us per drone and update (mean of %ld)\n",
                log->track_seconds / log->track_calls * 1e6, log->track_calls);
  }
  if (failed == 0) return 0;
  std::printf("  %d drone%s entered an occupied voxel or did not arrive%s\n", failed,
              failed == 1 ? "" : "s", allow_fail ? " (--allow-fail: exit 0)" : "");
  return allow_fail ? 0 : 1;
}

}  // namespace fleetmpc
