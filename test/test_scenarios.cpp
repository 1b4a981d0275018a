// Closed-loop scenarios of the paper on the embedded simulator.
#include <gtest/gtest.h>

#include "fleetmpc/fleet/runner.hpp"
#include "fleetmpc/fleet/scenario.hpp"

namespace fleetmpc {
namespace {

const std::string kConfig = FLEETMPC_CONFIG_DIR;

TEST(PaperSquare, ReproducesTheTableIExperiment) {
  // Given the paper's square scenario (Table I, paper weights and solver settings)
  const Scenario sc = loadScenario(kConfig + "/paper_square.yaml");
  // When it runs in closed loop
  const RunResult r = runScenario(sc);
  // Then every 2 m step ends within 6 cm (exact NMPC: 4.9 cm), overshoot <= 0.2 m, the last phase
  // ends within 2 cm, commands stay in [-1, 1] and no update fails.
  ASSERT_EQ(r.updates, 350);
  ASSERT_EQ(r.drones.size(), 1u);
  const DroneSummary& d = r.drones[0];
  ASSERT_EQ(d.phases.size(), 5u);
  for (std::size_t k = 0; k + 1 < d.phases.size(); ++k) {
    EXPECT_LE(d.phases[k].final_err_m, 0.06) << "phase at t = " << d.phases[k].t;
    EXPECT_LE(d.phases[k].overshoot_m, 0.2) << "phase at t = " << d.phases[k].t;
  }
  EXPECT_LE(d.phases.back().final_err_m, 0.02);
  EXPECT_LE(d.max_abs_u, 1.0);
  EXPECT_EQ(r.status_counts.count("ok") ? r.status_counts.at("ok") : 0, 350);
  const Percentiles res = percentiles(r.residual);
  EXPECT_LT(res.median, 1e-3);
}

TEST(PaperSquare, IsDeterministic) {
  const Scenario sc = loadScenario(kConfig + "/paper_square.yaml");
  RunOptions opt;
  opt.updates = 120;
  const RunResult a = runScenario(sc, opt), b = runScenario(sc, opt);
  ASSERT_EQ(a.rows.size(), b.rows.size());
  EXPECT_EQ(a.rows.back().state, b.rows.back().state);
}

TEST(PaperAvoidance, ReportsTheTrueMinimumDistance) {
  const Scenario sc = loadScenario(kConfig + "/paper_avoidance.yaml");
  const RunResult r = runScenario(sc);
  ASSERT_TRUE(r.drones[0].min_obstacle_distance_m.has_value());
  const double reported = *r.drones[0].min_obstacle_distance_m;
  // The 1 ms samples are at least as close as any update-time sample in the trajectory.
  double at_updates = 1e9;
  for (const TrajectoryRow& row : r.rows) {
    at_updates = std::min(at_updates, (row.state.head<3>() - Vec3(0, 0, 1)).norm());
  }
  EXPECT_LE(reported, at_updates + 1e-12);
  EXPECT_GE(reported, at_updates - 0.05);  // 0.1 s apart at < 1.5 m/s
  for (const PhaseSummary& p : r.drones[0].phases) EXPECT_LE(p.final_err_m, 0.05);
}

}  // namespace
}  // namespace fleetmpc
