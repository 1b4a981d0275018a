// Closed-loop scenarios of the paper on the embedded simulator.
#include <gtest/gtest.h>

#include <random>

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
  // The residual after each update (target steps make it jump for a few updates).
  const Percentiles res = percentiles(r.residual);
  EXPECT_LT(res.median, 1e-3);
  EXPECT_LT(res.p95, 1e-2);
  EXPECT_LT(res.max, 1.0);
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

namespace fleetmpc {
namespace {

int failedUpdates(const RunResult& r) {
  int failed = 0;
  for (const auto& [status, count] : r.status_counts) failed += status == "ok" ? 0 : count;
  return failed;
}

TEST(PaperSquareRobustness, RandomInitialPerturbationsNeverDiverge) {
  // Given 100 starts perturbed by up to +-0.5 m in position and +-0.5 rad in yaw
  const Scenario base = loadScenario(FLEETMPC_CONFIG_DIR "/paper_square.yaml");
  std::mt19937 rng(2026);
  std::uniform_real_distribution<double> pos(-0.5, 0.5), yaw(-0.5, 0.5);
  int divergences = 0;
  double worst_final = 0.0;
  for (int run = 0; run < 100; ++run) {
    Scenario sc = base;
    Vec6& x0 = sc.drones[0].initial_state;
    x0[0] += pos(rng);
    x0[1] += pos(rng);
    x0[2] += pos(rng);
    x0[3] += yaw(rng);
    // When each runs in closed loop
    const RunResult r = runScenario(sc);
    divergences += failedUpdates(r) > 0;
    worst_final = std::max(worst_final, r.drones[0].phases.back().final_err_m);
  }
  // Then none diverges and the last phase always ends within 5 cm
  EXPECT_EQ(divergences, 0);
  EXPECT_LE(worst_final, 0.05);
}

TEST(PaperSquareRobustness, ModelMismatchOfTwentyPercent) {
  const Scenario base = loadScenario(FLEETMPC_CONFIG_DIR "/paper_square.yaml");
  for (double fa : {0.8, 1.2}) {
    for (double fb : {0.8, 1.2}) {
      // Given a plant whose a_f and b_f differ by 20 % from the controller's model
      Scenario sc = base;
      sc.plant.has_model = true;
      sc.plant.model = sc.drones[0].model.velocity();
      sc.plant.model.a_f *= fa;
      sc.plant.model.b_f *= fb;
      const RunResult r = runScenario(sc);
      // Then no update fails and the last phase ends within 5 cm
      EXPECT_EQ(failedUpdates(r), 0) << fa << " " << fb;
      EXPECT_LE(r.drones[0].phases.back().final_err_m, 0.05) << fa << " " << fb;
    }
  }
}

}  // namespace
}  // namespace fleetmpc

namespace fleetmpc {
namespace {

class SafeAvoidance : public ::testing::TestWithParam<std::string> {};

TEST_P(SafeAvoidance, KeepsTheKeepOutDistanceAndReachesEveryTarget) {
  // Given the paper's avoidance task with the safe sigmoid (b = 30, a = 3), static or moving
  const Scenario sc = loadScenario(std::string(FLEETMPC_CONFIG_DIR "/") + GetParam() + ".yaml");
  // When it runs in closed loop
  const RunResult r = runScenario(sc);
  // Then the drone never comes closer than d_des - 2 cm (1 ms samples) and every target is
  // reached within 5 cm
  ASSERT_TRUE(r.drones[0].min_obstacle_distance_m.has_value());
  EXPECT_GE(*r.drones[0].min_obstacle_distance_m, 0.98);
  ASSERT_EQ(r.drones[0].phases.size(), 3u);
  for (const PhaseSummary& p : r.drones[0].phases) EXPECT_LE(p.final_err_m, 0.05) << p.t;
  EXPECT_EQ(r.status_counts.at("ok"), r.updates);
}

INSTANTIATE_TEST_SUITE_P(StaticAndMoving, SafeAvoidance,
                         ::testing::Values("safe_avoidance", "safe_avoidance_moving"));

// Given safe_avoidance's start, 4 m from a target behind the obstacle with b = 30 (u_s saturates
// over the horizon), when the solver initialises, then it reaches the OCP's optimality conditions
// (||H_u|| <= 1e-9). Newton with a line search on ||H_u|| alone stalls there at 0.35: its steps
// stop decreasing ||H_u||; the initialisation then minimises the single-shooting cost instead.
TEST(SafeAvoidance, InitialSolveReachesTheOptimumFromAFarTarget) {
  const Scenario sc = loadScenario(std::string(FLEETMPC_CONFIG_DIR "/") + "safe_avoidance.yaml");
  RunOptions opt;
  opt.updates = 1;
  const RunResult r = runScenario(sc, opt);
  EXPECT_LE(r.init_residual, 1e-9);
}

}  // namespace
}  // namespace fleetmpc
