// OMPL against the grid search of PathPlanner on the real maps (issue 18): the same random pairs
// (seeded, goals at the hold clearance, unconnected ones skipped), the same validity (field
// distance >= keep-out + margin / 2, motions checked every half voxel), RRT-Connect with OMPL's
// path simplification, 1 s per query. Prints success, planning time (median, p99, max) and path
// length for both. Built only where OMPL is installed (Debian libompl-dev); not part of CI.
#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/geometric/SimpleSetup.h>
#include <ompl/geometric/planners/rrt/RRTConnect.h>
#include <ompl/util/Console.h>

#include <chrono>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "fleetmpc/fleet/runner.hpp"
#include "map_scenario.hpp"

namespace ob = ompl::base;
namespace og = ompl::geometric;
using namespace fleetmpc;

int main(int argc, char** argv) {
  ompl::msg::setLogLevel(ompl::msg::LOG_NONE);
  const int pairs = argc > 2 ? std::stoi(argv[2]) : 50;
  const std::string path =
      argc > 1 ? argv[1] : std::string(FLEETMPC_CONFIG_DIR) + "/map_geb079.yaml";
  Scenario sc = loadScenario(path);
  ScenarioMap map = *loadScenarioMap(path);
  restrictArenaToMap(map, &sc);
  buildPlanner(&map, sc);
  const PathPlanner& planner = *map.planner;
  const DistanceField& field = *map.field;
  const double need = map.sigmoid.d + 0.5 * map.planner_settings.margin;
  const Box3& box = planner.box();

  auto space = std::make_shared<ob::RealVectorStateSpace>(3);
  ob::RealVectorBounds bounds(3);
  for (int a = 0; a < 3; ++a) {
    bounds.setLow(a, box.min[a]);
    bounds.setHigh(a, box.max[a]);
  }
  space->setBounds(bounds);
  og::SimpleSetup ss(space);
  ss.setStateValidityChecker([&](const ob::State* s) {
    const auto* v = s->as<ob::RealVectorStateSpace::StateType>();
    return field.distance(Vec3(v->values[0], v->values[1], v->values[2])) >= need;
  });
  // Motions checked every half voxel, as PathPlanner::segmentClearance.
  ss.getSpaceInformation()->setStateValidityCheckingResolution(0.5 * field.resolution() /
                                                               space->getMaximumExtent());
  ss.setPlanner(std::make_shared<og::RRTConnect>(ss.getSpaceInformation()));

  std::mt19937 rng(1);
  auto draw = [&] {
    Vec3 p;
    for (int a = 0; a < 3; ++a)
      p[a] = std::uniform_real_distribution<double>(box.min[a], box.max[a])(rng);
    return p;
  };
  auto drawHeld = [&] {
    for (;;) {
      const Vec3 p = draw();
      if (planner.checkPoint(p, &p).ok()) return p;
    }
  };
  PathSearchScratch scratch;
  std::vector<double> grid_s, ompl_s;
  double grid_len = 0.0, ompl_len = 0.0;
  int both = 0, ompl_fail = 0, grid_fail = 0, skipped = 0;
  for (int k = 0; k < pairs; ++k) {
    const Vec3 a = drawHeld(), b = drawHeld();
    if (!planner.checkPoint(b, &a).ok()) {
      ++skipped;  // not connected: the grid refuses at once, OMPL would search its whole budget
      continue;
    }
    std::vector<Vec3> gp;
    PlanStats st;
    const bool gok = planner.plan(a, b, &scratch, &gp, &st);
    grid_fail += !gok;
    if (gok) grid_s.push_back(st.seconds);
    ss.clear();
    ob::ScopedState<> s(space), g(space);
    for (int i = 0; i < 3; ++i) {
      s[i] = a[i];
      g[i] = b[i];
    }
    ss.setStartAndGoalStates(s, g);
    const auto t0 = std::chrono::steady_clock::now();
    const bool ook = ss.solve(1.0) == ob::PlannerStatus::EXACT_SOLUTION;
    if (ook) ss.simplifySolution(0.2);
    const double secs =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (!ook) {
      ++ompl_fail;
      continue;
    }
    ompl_s.push_back(secs);
    if (gok) {
      ++both;
      grid_len += st.length;
      ompl_len += ss.getSolutionPath().length();
    }
  }
  const Percentiles g = percentiles(grid_s), o = percentiles(ompl_s);
  std::printf("%s: %d pairs (%d not connected, skipped)\n", sc.name.c_str(), pairs, skipped);
  std::printf(
      "  grid A*      %3zu solved, %d failed: median %7.2f ms, p99 %7.2f ms, max %7.2f ms\n",
      grid_s.size(), grid_fail, g.median * 1e3, g.p99 * 1e3, g.max * 1e3);
  std::printf(
      "  OMPL RRTC    %3zu solved, %d failed: median %7.2f ms, p99 %7.2f ms, max %7.2f ms\n",
      ompl_s.size(), ompl_fail, o.median * 1e3, o.p99 * 1e3, o.max * 1e3);
  if (both > 0) {
    std::printf("  mean path length over %d pairs both solved: grid %.2f m, OMPL %.2f m\n", both,
                grid_len / both, ompl_len / both);
  }
  return 0;
}
