// Closed-loop scenarios of the paper on the embedded simulator.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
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

// The vertical tracking of a run (rows at the updates): the largest overshoot of z past each
// altitude step's target (along the step), and the RMS of z - z*.
struct VerticalTracking {
  double overshoot_m = 0.0, rms_m = 0.0;
};
VerticalTracking verticalTracking(const Scenario& sc, const RunResult& r) {
  VerticalTracking v;
  double sum2 = 0.0;
  for (const TrajectoryRow& row : r.rows) {
    const double e = row.state[2] - row.ref[2];
    sum2 += e * e;
    // The phase's step: from the previous target's altitude to this one's.
    const auto& targets = sc.drones[0].targets;
    std::size_t k = 0;
    while (k + 1 < targets.size() && targets[k + 1].t <= row.t) ++k;
    if (k == 0) continue;
    const double step = targets[k].state[2] - targets[k - 1].state[2];
    if (step != 0.0) v.overshoot_m = std::max(v.overshoot_m, step > 0 ? e : -e);
  }
  v.rms_m = std::sqrt(sum2 / r.rows.size());
  return v;
}

// config/paper_square_lag.yaml with the plant's and the lag model's tau_z set to `tau`, flown by
// the lag model and by the plain velocity model (same parameters, no lag) on the same plant.
struct LagComparison {
  RunResult lag, plain;
  VerticalTracking v_lag, v_plain;
};
LagComparison compareLagModels(double tau) {
  Scenario lag = loadScenario(kConfig + "/paper_square_lag.yaml");
  EXPECT_EQ(lag.drones[0].model.type, "velocity_lag");
  lag.plant.lag_z = tau;
  lag.drones[0].model.parameters["tau_z"] = tau;
  Scenario plain = lag;
  plain.drones[0].model.type = "velocity";
  plain.drones[0].model.parameters.erase("tau_z");
  plain.drones[0].model.parameters.erase("observer_gain");
  LagComparison c{runScenario(lag), runScenario(plain), {}, {}};
  c.v_lag = verticalTracking(lag, c.lag);
  c.v_plain = verticalTracking(plain, c.plain);
  std::printf(
      "paper_square_lag, lag %.1f s: z overshoot %.3f m (lag model) vs %.3f m (plain), z "
      "RMS error %.3f vs %.3f m, last-phase error %.3f vs %.3f m\n",
      tau, c.v_lag.overshoot_m, c.v_plain.overshoot_m, c.v_lag.rms_m, c.v_plain.rms_m,
      c.lag.drones[0].phases.back().final_err_m, c.plain.drones[0].phases.back().final_err_m);
  return c;
}

TEST(PaperSquareLag, TheLagModelArrivesWithoutTheVerticalOvershootOfThePlainModel) {
  // Given the square with 1 m altitude steps on a plant whose climb rate lags the command by
  // 0.5 s (the scenario file), flown by the 7-state lag model and by the plain velocity model
  const LagComparison c = compareLagModels(0.5);
  // Then the lag model arrives at every corner (within 6 cm, as the paper's square), every update
  // succeeds, and its altitude does not overshoot (measured 0.000 m) where the plain model's does
  // (0.034 m). It is not faster: knowing the lag, it climbs more gently within its 1 s horizon,
  // and its z RMS error (the steps included) is 6 % above the plain model's (0.345 vs 0.325 m).
  ASSERT_EQ(c.lag.drones[0].phases.size(), 5u);
  for (const PhaseSummary& p : c.lag.drones[0].phases) {
    EXPECT_LE(p.final_err_m, 0.06) << "phase at t = " << p.t;
  }
  EXPECT_EQ(c.lag.status_counts.count("ok") ? c.lag.status_counts.at("ok") : 0, c.lag.updates);
  EXPECT_LT(c.v_lag.overshoot_m, 0.01);
  EXPECT_GT(c.v_plain.overshoot_m, 0.02);
  EXPECT_LT(c.v_lag.rms_m, 1.1 * c.v_plain.rms_m);
}

TEST(PaperSquareLag, WithALongerLagThePlainModelOvershootsAndTheLagModelDoesNot) {
  // Given the same flight with a 1 s lag on the plant (and in the lag model)
  const LagComparison c = compareLagModels(1.0);
  // Then the plain model overshoots every altitude step by more than 10 cm (measured 0.165 m)
  // while the lag model stays within 2 cm (0.003 m) and still arrives at every corner
  EXPECT_GT(c.v_plain.overshoot_m, 0.1);
  EXPECT_LT(c.v_lag.overshoot_m, 0.02);
  for (const PhaseSummary& p : c.lag.drones[0].phases) {
    EXPECT_LE(p.final_err_m, 0.06) << "phase at t = " << p.t;
  }
  EXPECT_EQ(c.lag.status_counts.count("ok") ? c.lag.status_counts.at("ok") : 0, c.lag.updates);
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
