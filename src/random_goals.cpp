#include "random_goals.hpp"

#include <cmath>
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

}  // namespace fleetmpc
