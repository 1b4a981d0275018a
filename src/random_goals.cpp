#include "random_goals.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <random>
#include <stdexcept>

#include "fleetmpc/fleet/runner.hpp"
#include "fleetmpc/fleet/scenario.hpp"
#include "map_scenario.hpp"

namespace fleetmpc {

RandomGoalReport runRandomGoals(const std::string& path, const RandomGoalSettings& rs) {
  Scenario base = loadScenario(path);
  std::optional<ScenarioMap> map = loadScenarioMap(path);
  if (!map) throw ConfigError(path + ": random goals need a scenario with a map: section");
  if (base.drones.empty()) throw ConfigError(path + ": random goals need one drone to copy");
  restrictArenaToMap(*map, &base);
  buildPlanner(&*map, base);
  const PathPlanner& planner = *map->planner;
  RandomGoalReport report;
  report.scenario = base.name;
  report.keep_out = map->sigmoid.d;
  std::mt19937 rng(rs.seed);
  const Box3& box = planner.box();
  auto draw = [&] {
    Vec3 p;
    for (int a = 0; a < 3; ++a)
      p[a] = std::uniform_real_distribution<double>(box.min[a], box.max[a])(rng);
    return p;
  };
  // A free point: inside the volume, outside the keep-out, attached to the grid, and (goals)
  // far enough from the map for the drone to settle on it (checked as a target of itself).
  auto drawFree = [&](bool goal) {
    for (int tries = 0; tries < 100000; ++tries) {
      const Vec3 p = draw();
      if (goal ? planner.checkPoint(p, &p).ok() : planner.checkPoint(p).ok()) return p;
    }
    throw MapError(map->source + ": no free point found in 100000 draws");
  };
  PathSearchScratch scratch;
  const DroneSpec& proto = base.drones.front();
  const VelocityDroneParams proto_model = proto.model.velocity();
  const double top_speed = proto_model.a_f < 0.0 ? proto_model.b_f / -proto_model.a_f : 1.0;
  for (int k = 0; k < rs.pairs; ++k) {
    RandomGoalRun run;
    run.start = drawFree(rs.start_hold);
    do {
      run.goal = drawFree(true);
    } while ((run.goal - run.start).norm() < rs.min_distance);
    run.straight_m = (run.goal - run.start).norm();
    run.detour = planner.segmentClearance(run.start, run.goal) < map->sigmoid.d;
    std::vector<Vec3> path_points;
    PlanStats st;
    PointCheck why;
    if (!planner.plan(run.start, run.goal, &scratch, &path_points, &st, &why)) {
      run.refused = true;
      char text[320];
      PathPlanner::describe(run.goal, why, text, sizeof text);
      run.refusal = text;
      report.runs.push_back(run);
      continue;
    }
    run.plan_s = st.seconds;
    run.path_m = st.length;
    run.lower_bound_s = st.length / top_speed;
    if (rs.closed_loop) {
      Scenario sc = base;
      DroneSpec d = proto;
      d.initial_state.setZero();
      d.initial_state.head<3>() = run.start;
      d.targets.clear();
      TargetChange tc;
      tc.state.head<3>() = run.goal;
      d.targets.push_back(tc);
      sc.drones = {d};
      sc.obstacles.clear();
      sc.duration = std::ceil(run.lower_bound_s * 2.0 + rs.slack_s);
      sc.validate();
      RunOptions opt;
      addMapToRun(*map, &opt);
      addPlanningToRun(*map, sc, &opt);
      const RunResult r = runScenario(sc, opt);
      const DroneSummary& ds = r.drones.front();
      run.arrived = ds.arrived;
      run.arrival_s = ds.arrival_s.value_or(0.0);
      run.plan_unsafe_updates = ds.plan_unsafe_updates;
      run.final_error_m = (r.rows.back().state.head<3>() - run.goal).norm();
      for (const auto& p : ds.probes) {
        if (p.key == "min_map_distance_m") run.min_map_distance_m = p.value;
        if (p.key == "inside_occupied") run.inside_occupied = std::lround(p.value);
      }
    }
    report.runs.push_back(run);
  }
  return report;
}

RandomFleetReport runRandomFleet(const std::string& path, const RandomGoalSettings& rs) {
  Scenario base = loadScenario(path);
  std::optional<ScenarioMap> map = loadScenarioMap(path);
  if (!map) throw ConfigError(path + ": random goals need a scenario with a map: section");
  if (base.drones.size() < 2) throw ConfigError(path + ": --fleet needs a scenario of 2+ drones");
  restrictArenaToMap(*map, &base);
  buildPlanner(&*map, base);
  checkScenarioPoints(*map, base);  // the starts
  const PathPlanner& planner = *map->planner;
  RandomFleetReport report;
  report.scenario = base.name;
  report.keep_out = map->sigmoid.d;
  report.pair_keep_out = base.pair_avoidance.sigmoid.d;
  const double spacing = 2.5 * report.pair_keep_out;
  std::mt19937 rng(rs.seed);
  const Box3& box = planner.box();
  PathSearchScratch scratch;
  for (int round = 0; round < rs.pairs; ++round) {
    Scenario sc = base;
    RandomFleetRound out;
    out.drones = static_cast<int>(sc.drones.size());
    std::vector<Vec3> goals;
    std::vector<double> bound(sc.drones.size(), 0.0);
    for (std::size_t i = 0; i < sc.drones.size(); ++i) {
      DroneSpec& d = sc.drones[i];
      const Vec3 start = d.initial_state.head<3>();
      const VelocityDroneParams v = d.model.velocity();
      const double top_speed = v.a_f < 0.0 ? v.b_f / -v.a_f : 1.0;
      Vec3 goal = Vec3::Zero();
      bool found = false;
      for (int tries = 0; tries < 100000 && !found; ++tries) {
        for (int a = 0; a < 3; ++a)
          goal[a] = std::uniform_real_distribution<double>(box.min[a], box.max[a])(rng);
        if ((goal - start).norm() < rs.min_distance) continue;
        bool spaced = true;
        for (const Vec3& g : goals) spaced = spaced && (g - goal).norm() >= spacing;
        for (std::size_t j = 0; j < sc.drones.size() && spaced; ++j) {
          // Not on another drone's start either: it may still be there when this one arrives.
          if (j != i) spaced = (sc.drones[j].initial_state.head<3>() - goal).norm() >= spacing;
        }
        if (!spaced || !planner.checkPoint(goal, &goal).ok()) continue;
        std::vector<Vec3> pts;
        PlanStats st;
        if (!planner.plan(start, goal, &scratch, &pts, &st)) {
          ++out.refused;
          continue;
        }
        bound[i] = st.length / top_speed;
        found = true;
      }
      if (!found) throw MapError(map->source + ": no free goal found in 100000 draws");
      goals.push_back(goal);
      d.targets.clear();
      TargetChange tc;
      tc.state.head<3>() = goal;
      d.targets.push_back(tc);
    }
    sc.duration = std::ceil(*std::max_element(bound.begin(), bound.end()) * 2.0 + rs.slack_s);
    sc.validate();
    RunOptions opt;
    addMapToRun(*map, &opt);
    const std::shared_ptr<PlanningLog> log = addPlanningToRun(*map, sc, &opt);
    const RunResult r = runScenario(sc, opt);
    out.min_map_distance_m = std::numeric_limits<double>::infinity();
    for (std::size_t i = 0; i < r.drones.size(); ++i) {
      const DroneSummary& ds = r.drones[i];
      for (const auto& p : ds.probes) {
        if (p.key == "min_map_distance_m")
          out.min_map_distance_m = std::min(out.min_map_distance_m, p.value);
        if (p.key == "inside_occupied") out.inside_occupied += std::lround(p.value);
      }
      if (!ds.arrived) continue;
      ++out.arrived;
      out.last_arrival_s = std::max(out.last_arrival_s, ds.arrival_s.value_or(0.0));
      if (bound[i] > 0.0) out.time_over_bound.push_back(ds.arrival_s.value_or(0.0) / bound[i]);
    }
    out.min_separation_m = r.closest_pair ? r.closest_pair->distance_m : 0.0;
    out.plan_s = log->plan_seconds;
    out.drone_replans = log->drone_replans;
    report.rounds.push_back(std::move(out));
  }
  return report;
}

}  // namespace fleetmpc
