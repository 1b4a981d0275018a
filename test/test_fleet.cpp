// The fleet: pair terms, pruning, resizing, symmetric deadlock, arena scenarios, bad fleet input.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <functional>
#include <random>
#include <thread>

#include "fleetmpc/core/cmscgmres.hpp"
#include "fleetmpc/fleet/arena.hpp"
#include "fleetmpc/fleet/controller.hpp"
#include "fleetmpc/fleet/pair_costs.hpp"
#include "fleetmpc/fleet/plant.hpp"
#include "fleetmpc/fleet/runner.hpp"
#include "fleetmpc/fleet/scenario.hpp"

namespace fleetmpc {
namespace {

const std::string kConfig = FLEETMPC_CONFIG_DIR;

Vec centralGradient(const std::function<double(const Vec&)>& f, const Vec& x) {
  constexpr double h = 1e-6;
  Vec g(x.size());
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    Vec xp = x, xm = x;
    xp[i] += h;
    xm[i] -= h;
    g[i] = (f(xp) - f(xm)) / (2 * h);
  }
  return g;
}

// Three drones close enough that every pair term is well away from zero.
Vec threeDroneState() {
  Vec x(18);
  x << 0.3, -0.4, 1.2, 0.7, 0.5, -0.2,  //
      0.9, 0.1, 1.0, -2.5, -0.3, 0.4,   //
      -0.2, 0.5, 1.4, 3.0, 0.2, 0.6;
  return x;
}

std::shared_ptr<PairSet> allPairsOfThree() {
  auto set = std::make_shared<PairSet>();
  set->x_offsets = {0, 6, 12};
  set->setAllPairs();
  return set;
}

TEST(PairTerms, GradientsWithRespectToBothDronesMatchCentralDifferences) {
  const Vec x = threeDroneState(), u = Vec::Zero(12);
  SigmoidParams sp{3.0, 30.0, 1.0};
  const auto set = allPairsOfThree();
  const std::vector<CostTermPtr> terms = {std::make_shared<PairwiseSigmoidCost>(set, sp),
                                          std::make_shared<PairRotationBiasCost>(set, sp, 2.0),
                                          std::make_shared<PairAvoidanceCost>(set, sp, 2.0)};
  for (const CostTermPtr& term : terms) {
    SCOPED_TRACE(term->name());
    EXPECT_NO_THROW(term->checkSizes(18, 12));
    EXPECT_THROW(term->checkSizes(14, 12), std::invalid_argument);  // the third drone: 12..17
    Vec gx = Vec::Zero(18), gu = Vec::Zero(12);
    term->addGradient(0.0, x, u, gx, gu);
    const Vec num = centralGradient([&](const Vec& xx) { return term->value(0.0, xx, u); }, x);
    for (int i = 0; i < 18; ++i) {
      EXPECT_NEAR(gx[i], num[i], 1e-6 * std::max(0.1, std::abs(num[i]))) << "entry " << i;
    }
    EXPECT_GT(gx.segment<3>(0).norm(), 1e-3);  // both drones of a pair get a gradient
    EXPECT_GT(gx.segment<3>(6).norm(), 1e-3);
    EXPECT_EQ(gu.norm(), 0.0);
  }
}

TEST(PairTerms, SigmoidExpansionIsTheGradientAndItsJacobianAboutTheBase) {
  // Given the pair sigmoid over two stages of three drones (a stage-batched term with an
  // expansion), the second stage shifted
  const SigmoidParams sp{3.0, 30.0, 1.0};
  const auto set = allPairsOfThree();
  const PairwiseSigmoidCost term(set, sp);
  ASSERT_TRUE(term.batchesStages());
  const int count = 2, nx = 18;
  ASSERT_EQ(term.linearizationSize(count), count * (1 + 11 * 3));
  Vec xs(count * nx);
  xs << threeDroneState(), threeDroneState() + Vec::Constant(nx, 0.05);
  const Vec u = Vec::Zero(12);
  // When it is linearised about xs
  std::vector<double> data(term.linearizationSize(count), std::nan(""));
  Vec g_base = Vec::Zero(count * nx), g_exact = Vec::Zero(count * nx);
  term.linearizeOverStages(0.0, 0.1, xs.data(), nx, count, g_base.data(), data.data());
  term.addStateGradientOverStages(0.0, 0.1, xs.data(), nx, count, g_exact.data());
  // Then the gradient it returns there is the exact one, bit for bit
  EXPECT_EQ(g_base, g_exact);
  // And the expansion at xs is that gradient, and its slope along any direction is the
  // gradient's (central differences): the error at xs + s v falls as s^2
  Vec g_lin = Vec::Zero(count * nx);
  term.addLinearizedGradientOverStages(xs.data(), nx, count, data.data(), g_lin.data());
  EXPECT_LT((g_lin - g_exact).norm(), 1e-12 * g_exact.norm());
  std::mt19937 rng(7);
  std::normal_distribution<double> normal;
  Vec v(count * nx);
  for (Eigen::Index i = 0; i < v.size(); ++i) v[i] = normal(rng);
  double previous = 0.0;
  for (const double step : {1e-3, 1e-4}) {
    const Vec xp = xs + step * v;
    Vec lin = Vec::Zero(count * nx), exact = Vec::Zero(count * nx);
    term.addLinearizedGradientOverStages(xp.data(), nx, count, data.data(), lin.data());
    term.addStateGradientOverStages(0.0, 0.1, xp.data(), nx, count, exact.data());
    const double err = (lin - exact).norm();
    EXPECT_GT((exact - g_exact).norm(), 20.0 * err) << step;  // the first order is captured
    if (previous > 0.0) {
      EXPECT_NEAR(err / previous, 1e-2, 3e-3);  // a second-order remainder
    }
    previous = err;
  }
  // And a pair set with a duplicate (more pairs than its drones have) is refused, not written
  // past the expansion's room
  auto twice = allPairsOfThree();
  twice->pairs.push_back(twice->pairs.front());
  const PairwiseSigmoidCost duplicated(twice, sp);
  try {
    duplicated.linearizeOverStages(0.0, 0.1, xs.data(), nx, count, g_base.data(), data.data());
    ADD_FAILURE() << "no error";
  } catch (const std::logic_error& e) {
    EXPECT_NE(std::string(e.what()).find("4 pairs, more than the 3 distinct pairs of its 3"),
              std::string::npos)
        << e.what();
  }
  // And the slope: (g(xs + h v) - g(xs - h v)) / 2h against J v from the expansion
  constexpr double h = 1e-6;
  const Vec xp = xs + h * v, xm = xs - h * v;
  Vec gp = Vec::Zero(count * nx), gm = Vec::Zero(count * nx), lp = Vec::Zero(count * nx);
  term.addStateGradientOverStages(0.0, 0.1, xp.data(), nx, count, gp.data());
  term.addStateGradientOverStages(0.0, 0.1, xm.data(), nx, count, gm.data());
  term.addLinearizedGradientOverStages(xp.data(), nx, count, data.data(), lp.data());
  const Vec central = (gp - gm) / (2 * h), jv = (lp - g_exact) / h;
  for (Eigen::Index i = 0; i < jv.size(); ++i) {
    EXPECT_NEAR(jv[i], central[i], 1e-6 * std::max(1.0, std::abs(central[i]))) << "entry " << i;
  }
}

TEST(PairTerms, FusedPairAvoidanceEqualsTheSumOfItsTwoTerms) {
  // One pass with one exponential per pair must give what the two terms give apart, also for a
  // pair beyond the cut-off (drone 2 is moved 5 m away from the others in the second state).
  SigmoidParams sp{3.0, 30.0, 1.0};
  const auto set = allPairsOfThree();
  const PairwiseSigmoidCost sigmoid(set, sp);
  const PairRotationBiasCost bias(set, sp, 2.0);
  const PairAvoidanceCost fused(set, sp, 2.0);
  Vec far = threeDroneState();
  far.segment<3>(12) += Vec3(5.0, 0.0, 0.0);
  for (const Vec& x : {threeDroneState(), far}) {
    const Vec u = Vec::Zero(12);
    Vec g_apart = Vec::Zero(18), g_fused = Vec::Zero(18), gu = Vec::Zero(12);
    sigmoid.addGradient(0.0, x, u, g_apart, gu);
    bias.addGradient(0.0, x, u, g_apart, gu);
    fused.addGradient(0.0, x, u, g_fused, gu);
    EXPECT_NEAR(fused.value(0.0, x, u), sigmoid.value(0.0, x, u) + bias.value(0.0, x, u), 1e-12);
    EXPECT_LE((g_fused - g_apart).norm(), 1e-12 * g_apart.norm());
    EXPECT_GT(g_apart.norm(), 1e-3);
  }
  EXPECT_THROW(PairAvoidanceCost(set, sp, 0.0), std::invalid_argument);
}

TEST(PairTerms, RotationBiasRewardsCounterClockwisePassing) {
  // Two drones 1 m apart on the x axis; drone 0 moving +y (world frame, yaw 0), drone 1 still.
  auto set = std::make_shared<PairSet>();
  set->x_offsets = {0, 6};
  set->setAllPairs();
  PairRotationBiasCost bias(set, SigmoidParams{3.0, 30.0, 1.0}, 1.0);
  Vec x = Vec::Zero(12);
  x[0] = 1.0;
  x[4] = 0.0;
  x[5] = 0.5;  // drone 0: p - p1 = (1, 0), velocity (0, 0.5): counter-clockwise
  const double ccw = bias.value(0, x, Vec::Zero(8));
  x[5] = -0.5;
  const double cw = bias.value(0, x, Vec::Zero(8));
  EXPECT_LT(ccw, 0.0);
  EXPECT_GT(cw, 0.0);
  EXPECT_NEAR(ccw, -cw, 1e-15);
}

TEST(PairPruning, CutoffIsWhereValueAndGradientFallBelow1e12OfB) {
  for (const SigmoidParams& p : {SigmoidParams{6.0, 3.0, 1.0}, SigmoidParams{8.0, 30.0, 1.0},
                                 SigmoidParams{3.0, 30.0, 2.0}}) {
    const double rc = sigmoidCutoffDistance(p);
    double v, dv;
    sigmoidOfSquaredDistance(p, rc * rc, &v, &dv);
    EXPECT_LE(std::max(v, 2 * rc * std::abs(dv)), 1e-12 * p.b * (1 + 1e-6));
    const double r = 0.99 * rc;  // and not much farther out than needed
    sigmoidOfSquaredDistance(p, r * r, &v, &dv);
    EXPECT_GT(std::max(v, 2 * r * std::abs(dv)), 1e-12 * p.b);
  }
}

TEST(PairPruning, FindsEveryPairThatComesWithinTheCutoffAndEachOnce) {
  // Given 60 drones with random 10-stage plans in a 30 m x 30 m x 4 m arena
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> pos(-15, 15), z(0, 4), step(-0.4, 0.4);
  const int m = 60, nx = 6 * m, stages = 10;
  std::vector<int> offsets(m);
  Vec states(nx * (stages + 1));
  for (int i = 0; i < m; ++i) {
    offsets[i] = 6 * i;
    Vec3 p(pos(rng), pos(rng), z(rng));
    for (int k = 0; k <= stages; ++k) {
      states.segment<3>(k * nx + offsets[i]) = p;
      p += Vec3(step(rng), step(rng), step(rng));
    }
  }
  const double cutoff = 2.5, slack = 0.3;
  PairPruner pruner(m, cutoff, slack);
  std::vector<DronePair> found;
  found.reserve(m * (m - 1) / 2);
  pruner.findPairs(states, nx, stages, offsets, &found);
  // Then exactly the pairs closer than cutoff + 2 slack at some stage are candidates ...
  int needed = 0;
  for (int i = 0; i < m; ++i) {
    for (int j = i + 1; j < m; ++j) {
      double closest = 1e9;  // the pair term at stage k sees both drones at stage k
      for (int k = 0; k <= stages; ++k) {
        closest = std::min(closest, (states.segment<3>(k * nx + offsets[i]) -
                                     states.segment<3>(k * nx + offsets[j]))
                                        .norm());
      }
      const bool listed = std::find(found.begin(), found.end(), DronePair{i, j}) != found.end();
      if (closest <= cutoff + 2 * slack) ++needed;
      EXPECT_EQ(listed, closest <= cutoff + 2 * slack) << i << "," << j << " at " << closest;
    }
  }
  // ... each once, sorted, and far fewer than all pairs.
  for (std::size_t k = 1; k < found.size(); ++k) {
    const DronePair &p = found[k - 1], &q = found[k];
    EXPECT_TRUE(p.i < q.i || (p.i == q.i && p.j < q.j));
  }
  EXPECT_GT(needed, 10);
  EXPECT_EQ(found.size(), std::size_t(needed));
  EXPECT_LT(found.size(), std::size_t(m * (m - 1) / 8));
}

TEST(PairPruning, ClosedLoopEqualsAllPairsWithin1e9) {
  // Given circle20 with pruning on and off
  Scenario on = loadScenario(kConfig + "/arena_circle20.yaml");
  Scenario off = on;
  off.pair_avoidance.pruning = false;
  RunOptions opt;
  opt.updates = 120;  // into the crowded centre
  const RunResult a = runScenario(on, opt), b = runScenario(off, opt);
  ASSERT_EQ(a.rows.size(), b.rows.size());
  double worst = 0.0;
  for (std::size_t k = 0; k < a.rows.size(); ++k) {
    worst = std::max(worst, (a.rows[k].u - b.rows[k].u).cwiseAbs().maxCoeff());
    worst = std::max(worst, (a.rows[k].state - b.rows[k].state).cwiseAbs().maxCoeff());
  }
  EXPECT_LE(worst, 1e-9);
  // and pruning did drop pairs: most of them while the drones are spread on the circle
  EXPECT_LT(a.active_pairs[1], 190 / 2);
  EXPECT_TRUE(
      std::all_of(b.active_pairs.begin(), b.active_pairs.end(), [](int n) { return n == 190; }));
}

TEST(Fleet, OneDroneThroughTheFleetIsTheSingleDroneController) {
  // paper_square through runScenario (FleetController, M = 1) ...
  const Scenario sc = loadScenario(kConfig + "/paper_square.yaml");
  RunOptions opt;
  opt.updates = 200;
  const RunResult fleet = runScenario(sc, opt);
  // ... against the core alone: model, tracking and bound costs, solver, plant.
  const DroneSpec& d = sc.drones[0];
  OptimalControlProblem ocp;
  ocp.addBlock(std::make_shared<VelocityDroneModel>(d.model.velocity()));
  auto tracking = std::make_shared<QuadraticTrackingCost>(0, 0, d.q, d.r, d.qf, 3);
  ocp.addCost(tracking);
  ocp.addCost(std::make_shared<InputBoundCost>(0, d.umin, d.umax, d.bounds));
  CmscgmresSolver solver(&ocp, sc.solver);
  SimulatedDrone plant(d.model.velocity(), 0.0, 0.0, d.initial_state);
  const double dt = sc.solver.sampling_period;
  ASSERT_EQ(fleet.rows.size(), 200u);
  for (int k = 0; k < 200; ++k) {
    const double t = k * dt;
    tracking->setTarget(d.targetAt(t));
    if (k == 0) solver.initialize(t, plant.state());
    solver.update(t, plant.state());
    const Vec4 u = solver.firstInput().cwiseMax(d.umin).cwiseMin(d.umax);
    ASSERT_EQ(u, fleet.rows[k].u) << "update " << k;
    ASSERT_EQ(plant.state(), fleet.rows[k].state) << "update " << k;
    for (int s = 0; s < 100; ++s) plant.step(u, dt / 100);
  }
}

DroneSpec droneAt(int id, const Vec3& start, const Vec3& goal) {
  DroneSpec d;
  d.id = id;
  d.initial_state << start, 0, 0, 0;
  TargetChange tc;
  tc.state << goal, 0, 0, 0;
  d.targets = {tc};
  return d;
}

Scenario antipodalPair(double lateral_bias) {
  // Exactly mirror-symmetric head-on swap: x -> -x maps the problem onto itself.
  Scenario sc;
  sc.name = "antipodal_pair";
  sc.duration = 20.0;
  sc.drones = {droneAt(0, {-3, 0, 1.5}, {3, 0, 1.5}), droneAt(1, {3, 0, 1.5}, {-3, 0, 1.5})};
  sc.pair_avoidance.sigmoid = {8.0, 30.0, 1.0};
  sc.pair_avoidance.approach_distance = 1.5;
  sc.pair_avoidance.lateral_bias = lateral_bias;
  return sc;
}

TEST(Fleet, ExactlySymmetricSwapDeadlocksUnderPureRepulsion) {
  const RunResult r = runScenario(antipodalPair(0.0));
  // Neither drone gets past the other: the symmetric stall the right-hand rule exists for.
  EXPECT_FALSE(r.drones[0].arrived);
  EXPECT_FALSE(r.drones[1].arrived);
  EXPECT_NEAR(r.rows.back().state[1], 0.0, 1e-9);  // stays on the axis
}

TEST(Fleet, ExactlySymmetricSwapResolvesWithTheRightHandRule) {
  const RunResult r = runScenario(antipodalPair(2.0));
  EXPECT_TRUE(r.drones[0].arrived);
  EXPECT_TRUE(r.drones[1].arrived);
  EXPECT_GE(r.closest_pair->distance_m, 0.98);
  EXPECT_EQ(r.status_counts.count("ok") ? r.status_counts.at("ok") : 0, r.updates);
}

void expectArenaHolds(const std::string& name) {
  const Scenario sc = loadScenario(kConfig + "/" + name + ".yaml");
  const RunResult r = runScenario(sc);
  ASSERT_TRUE(r.keep_out_m && r.closest_pair);
  EXPECT_GE(r.closest_pair->distance_m, *r.keep_out_m - 0.02)
      << "drones " << r.closest_pair->drone_a << ", " << r.closest_pair->drone_b
      << " at t = " << r.closest_pair->t;
  for (const DroneSummary& d : r.drones) EXPECT_TRUE(d.arrived) << "drone " << d.id;
  EXPECT_EQ(r.status_counts.count("non-finite"), 0u);
}

TEST(Arena, Swap4EveryDroneArrivesAndKeepsDdes) {
  expectArenaHolds("arena_swap4");
}
TEST(Arena, Circle8EveryDroneArrivesAndKeepsDdes) {
  expectArenaHolds("arena_circle8");
}
// The larger arenas take seconds, not minutes: they run by default too.
TEST(Arena, Circle20EveryDroneArrivesAndKeepsDdes) {
  expectArenaHolds("arena_circle20");
}
TEST(Arena, Factory16EveryDroneArrivesAndKeepsDdes) {
  expectArenaHolds("arena_factory16");
}
TEST(Arena, Circle50EveryDroneArrivesAndKeepsDdes) {
  expectArenaHolds("arena_circle50");
}

// solver.threads: the closed loop of `sc` with `threads` against one thread, the largest
// difference of any input, state and residual over the run.
double threadsDifference(Scenario sc, int threads, int updates) {
  RunOptions opt;
  opt.updates = updates;
  sc.solver.threads = 1;
  const RunResult one = runScenario(sc, opt);
  sc.solver.threads = threads;
  const RunResult many = runScenario(sc, opt);
  EXPECT_EQ(one.rows.size(), many.rows.size());
  EXPECT_EQ(one.updates, updates);
  double worst = 0.0;
  for (std::size_t k = 0; k < std::min(one.rows.size(), many.rows.size()); ++k) {
    worst = std::max(worst, (one.rows[k].u - many.rows[k].u).cwiseAbs().maxCoeff());
    worst = std::max(worst, (one.rows[k].state - many.rows[k].state).cwiseAbs().maxCoeff());
  }
  for (std::size_t k = 0; k < std::min(one.residual.size(), many.residual.size()); ++k) {
    worst = std::max(worst, std::abs(one.residual[k] - many.residual[k]));
  }
  return worst;
}

TEST(Threads, ArenaClosedLoopWithTwoAndThreeThreadsEqualsOneThread) {
  // Given circle20 without the lateral bias (the pair sigmoid batched over stages and linearised
  // in the products; every other term inside one drone), 300 updates through the crowded centre
  Scenario sc = loadScenario(kConfig + "/arena_circle20.yaml");
  sc.pair_avoidance.lateral_bias = 0.0;
  // (a fleet gets its pool, one drone none: the comparisons below compare threads with one)
  for (const int n : {2, 3}) {
    SolverSettings s = sc.solver;
    s.threads = n;
    EXPECT_EQ(FleetController(sc.drones, {}, sc.pair_avoidance, s).solver().threads(), n);
    EXPECT_EQ(FleetController({sc.drones[0]}, {}, sc.pair_avoidance, s).solver().threads(), 1);
  }
  // then two and three threads give one thread's run (the same arithmetic per drone)
  EXPECT_LE(threadsDifference(sc, 2, 300), 1e-12);
  EXPECT_LE(threadsDifference(sc, 3, 300), 1e-12);
  // and arena_swap4 with four threads: one drone per thread
  EXPECT_LE(threadsDifference(loadScenario(kConfig + "/arena_swap4.yaml"), 4, 200), 1e-12);
}

TEST(Threads, BiasedArenaWallsMovingObstacleAndOneDroneEqualOneThread) {
  // Given circle20 with the right-hand rule (a per-stage term over all drones that keeps scratch:
  // evaluated on one thread between the passes) and factory16 (walls, four drones per thread)
  Scenario circle = loadScenario(kConfig + "/arena_circle20.yaml");
  ASSERT_GT(circle.pair_avoidance.lateral_bias, 0.0);
  EXPECT_LE(threadsDifference(circle, 2, 200), 1e-12);
  EXPECT_LE(threadsDifference(loadScenario(kConfig + "/arena_factory16.yaml"), 2, 200), 1e-12);
  // and a drone avoiding a moving obstacle carried as states (a term spanning two blocks)
  EXPECT_LE(threadsDifference(loadScenario(kConfig + "/paper_avoidance_moving.yaml"), 2, 200),
            1e-12);
  // and one drone (one block: the solver makes no pool)
  EXPECT_LE(threadsDifference(loadScenario(kConfig + "/paper_square.yaml"), 2, 200), 1e-12);
}

// The process's CPU time (all threads) over `wall` of the calling thread's sleep.
double cpuSecondsWhileSleeping(std::chrono::milliseconds wall) {
  const auto cpu = [] {
    timespec ts{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
  };
  const double before = cpu();
  std::this_thread::sleep_for(wall);
  return cpu() - before;
}

TEST(Threads, WorkersParkWhenPeriodicUpdatesStop) {
  // Given circle20 on two threads updated every 5 ms (the workers learn the period and wake
  // themselves before each update)
  Scenario sc = loadScenario(kConfig + "/arena_circle20.yaml");
  sc.solver.threads = 2;
  FleetController c(sc.drones, {}, sc.pair_avoidance, sc.solver, {}, sc.arena);
  ASSERT_EQ(c.solver().threads(), 2) << "no pool: nothing here would be tested";
  std::vector<Vec6> x;
  for (const DroneSpec& d : sc.drones) x.push_back(d.initial_state);
  auto next = std::chrono::steady_clock::now();
  for (int k = 0; k < 40; ++k) {
    std::this_thread::sleep_until(next += std::chrono::milliseconds(5));
    ASSERT_EQ(c.update(0.1 * k, x, {}).info.status, SolveStatus::kOk);
  }
  // then once the updates stop the worker is parked: past the expected next update and its spin
  // (5 ms + 0.5 ms), 200 ms cost the process almost no CPU time (a spinning worker: 200 ms)
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  const double idle = cpuSecondsWhileSleeping(std::chrono::milliseconds(200));
  EXPECT_LT(idle, 0.01) << "CPU seconds while no update came";
  // and an update after the pause still works (the parked worker is woken)
  EXPECT_EQ(c.update(5.0, x, {}).info.status, SolveStatus::kOk);
}

TEST(Threads, MoreThreadsThanCoresIsAWarning) {
  Scenario sc = loadScenario(kConfig + "/arena_swap4.yaml");
  sc.solver.threads = 64;
  sc.validate();
  const unsigned cores = std::thread::hardware_concurrency();
  if (cores == 0 || cores >= 64) GTEST_SKIP() << "cores unknown or >= 64";
  const std::string want =
      "solver.threads = 64 is more than this machine's " + std::to_string(cores) + " cores";
  EXPECT_TRUE(std::any_of(sc.warnings.begin(), sc.warnings.end(),
                          [&](const std::string& w) { return w.find(want) != std::string::npos; }))
      << "no warning '" << want << "'";
}

TEST(Fleet, ResizingKeepsTheOtherDronesWarmStart) {
  Scenario sc = loadScenario(kConfig + "/arena_swap4.yaml");
  std::vector<DroneSpec> three(sc.drones.begin(), sc.drones.begin() + 3);
  FleetController c(three, {}, sc.pair_avoidance, sc.solver);
  std::vector<Vec6> x;
  for (const DroneSpec& d : three) x.push_back(d.initial_state);
  for (int k = 0; k < 5; ++k) c.update(0.1 * k, x, {});
  const Vec before = c.solver().inputs();
  // A fourth drone joins: the three keep their planned inputs, the new one starts at hover.
  c.addDrone(sc.drones[3]);
  ASSERT_EQ(c.droneCount(), 4);
  const Vec& after = c.solver().inputs();
  ASSERT_EQ(after.size(), 4 * 4 * sc.solver.stages);
  for (int k = 0; k < sc.solver.stages; ++k) {
    EXPECT_EQ(after.segment(16 * k, 12), before.segment(12 * k, 12)) << "stage " << k;
    EXPECT_EQ(after.segment(16 * k + 12, 4).norm(), 0.0);
  }
  x.push_back(sc.drones[3].initial_state);
  const ControlOutput& out = c.update(0.5, x, {});
  EXPECT_EQ(out.info.status, SolveStatus::kOk);
  EXPECT_EQ(out.commands.size(), 4u);
  // Drone 1 leaves: indices shift, drone 2's plan moves with it.
  const Vec plan2 = c.solver().inputs().segment(8, 4);
  c.removeDrone(1);
  EXPECT_EQ(c.indexOf(2), 1);
  EXPECT_EQ(c.solver().inputs().segment(4, 4), plan2);
  x.erase(x.begin() + 1);
  EXPECT_EQ(c.update(0.6, x, {}).info.status, SolveStatus::kOk);
  EXPECT_THROW(c.addDrone(sc.drones[0]), std::invalid_argument);  // id 0 is in the fleet
  EXPECT_THROW(c.removeDrone(17), std::invalid_argument);
  // Down to no drone: nothing to command, no crash.
  for (int id : {0, 2, 3}) c.removeDrone(id);
  EXPECT_EQ(c.update(0.7, {}, {}).commands.size(), 0u);
}

TEST(Fleet, TwoResizesBetweenUpdatesKeepTheWarmStart) {
  // Two drones join at once (a bridge hosting several drones starts): drone 0 keeps its plan
  // through both rebuilds, though the solver in between never ran.
  Scenario sc = loadScenario(kConfig + "/arena_swap4.yaml");
  FleetController c({sc.drones[0]}, {}, sc.pair_avoidance, sc.solver);
  std::vector<Vec6> x{sc.drones[0].initial_state};
  for (int k = 0; k < 5; ++k) c.update(0.1 * k, x, {});
  const Vec before = c.solver().inputs();
  ASSERT_GT(before.norm(), 0.1);
  c.addDrone(sc.drones[1]);
  c.addDrone(sc.drones[2]);
  const Vec& after = c.solver().inputs();
  for (int k = 0; k < sc.solver.stages; ++k) {
    EXPECT_EQ(after.segment(12 * k, 4), before.segment(4 * k, 4)) << "stage " << k;
  }
  c.removeDrone(1);
  c.removeDrone(2);
  EXPECT_EQ(c.solver().inputs(), before);
}

std::string fleetYaml(const std::string& drones) {
  return "name: t\nduration: 1.0\npair_avoidance: {d: 1.0}\ndrones:\n" + drones;
}

void expectConfigError(const std::string& yaml, const std::vector<std::string>& needles) {
  try {
    parseScenario(yaml, "fleet.yaml");
    FAIL() << "expected ConfigError";
  } catch (const ConfigError& e) {
    for (const std::string& n : needles) {
      EXPECT_NE(std::string(e.what()).find(n), std::string::npos) << e.what() << " lacks " << n;
    }
  }
}

const std::string kDrone0 =
    "  - {id: 0, initial_state: [0, 0, 1, 0, 0, 0], targets: [{t: 0, state: [1, 0, 1, 0]}]}\n";

TEST(FleetInput, DuplicateIdsNoDronesAndMissingTargetsAreErrors) {
  expectConfigError(fleetYaml(kDrone0 + kDrone0), {"fleet.yaml", "drones[1].id", "duplicate", "0"});
  expectConfigError("name: t\nduration: 1.0\ndrones: []\n", {"fleet.yaml", "drones", "non-empty"});
  expectConfigError(fleetYaml("  - {id: 3, initial_state: [0, 0, 1, 0, 0, 0]}\n"),
                    {"drones[0].targets", "missing"});
  expectConfigError(
      fleetYaml(kDrone0 + "  - {id: 4, initial_state: [5, 0, 1, 0, 0, 0], targets: []}\n"),
      {"drones[1].targets", "non-empty"});
  expectConfigError(
      "name: t\nduration: 1.0\npair_avoidance: {lateral_bias: -1}\ndrones:\n" + kDrone0,
      {"pair_avoidance.lateral_bias", "'-1'"});
  expectConfigError("name: t\nduration: 1.0\npair_avoidance: {pruning: maybe}\ndrones:\n" + kDrone0,
                    {"pair_avoidance.pruning", "true or false"});
}

TEST(FleetInput, DronesStartingInsideTheKeepOutDistanceAreAWarning) {
  const Scenario sc =
      parseScenario(fleetYaml(kDrone0 + "  - {id: 7, initial_state: [0.6, 0, 1, 0, 0, 0], targets: "
                                        "[{t: 0, state: [3, 0, 1, 0]}]}\n"),
                    "fleet.yaml");
  ASSERT_EQ(sc.warnings.size(), 1u);
  EXPECT_NE(sc.warnings[0].find("drones 0 and 7 start 0.600 m apart"), std::string::npos)
      << sc.warnings[0];
  const RunResult r = runScenario(sc);
  EXPECT_EQ(r.warnings, sc.warnings);
  EXPECT_NE(summaryJson(r).find("start 0.600 m apart"), std::string::npos);
}

}  // namespace
}  // namespace fleetmpc

namespace fleetmpc {
namespace {

TEST(Arena, CircleScenariosInConfigFollowTheBenchmarkRule) {
  // config/arena_circle*.yaml (written by tools/make_arena_scenarios.py) and circleScenario()
  // (used by `fleetmpc bench --drones`) place the drones identically.
  for (int m : {8, 20, 50}) {
    const Scenario file = loadScenario(kConfig + "/arena_circle" + std::to_string(m) + ".yaml");
    const Scenario generated = circleScenario(m, file);
    ASSERT_EQ(file.drones.size(), generated.drones.size());
    for (int i = 0; i < m; ++i) {
      EXPECT_LT((file.drones[i].initial_state - generated.drones[i].initial_state).norm(), 1e-5);
      EXPECT_LT(
          (file.drones[i].targets.back().state - generated.drones[i].targets.back().state).norm(),
          1e-5);
    }
    // neighbours start at least 1.5 d_des apart
    const double d = file.pair_avoidance.sigmoid.d;
    EXPECT_GE((file.drones[0].initial_state - file.drones[1].initial_state).head<3>().norm(),
              1.5 * d - 1e-5);
  }
}

}  // namespace
}  // namespace fleetmpc

namespace fleetmpc {
namespace {

TEST(Fleet, ExtraDroneCostsAndProbesPlugIntoTheRun) {
  // Given paper_avoidance, once with its obstacle carried as states and once with the same
  // sigmoid as a per-drone cost factory (how map costs enter) and the obstacle distance as a probe
  const Scenario with_obstacle = loadScenario(kConfig + "/paper_avoidance.yaml");
  Scenario with_factory = with_obstacle;
  const ObstacleSpec o = with_factory.obstacles.at(0);
  with_factory.obstacles.clear();
  RunOptions opt;
  opt.updates = 150;
  const RunResult a = runScenario(with_obstacle, opt);
  opt.drone_costs.push_back(eachDrone([o](int x_offset) {
    return SigmoidAvoidanceCost::toPoint(x_offset, o.position, o.sigmoid);
  }));
  opt.probes.push_back({"min_point_distance_m",
                        [o](const Vec3& p) { return (p - o.position).norm(); },
                        PositionProbe::Reduce::kMin});
  opt.probes.push_back({"samples_below_0_9_m", [](const Vec3& p) { return p[2] < 0.9 ? 1.0 : 0.0; },
                        PositionProbe::Reduce::kSum});
  const RunResult b = runScenario(with_factory, opt);
  // Then the drone flies the same path, and the probes report what the runner measured
  ASSERT_EQ(a.rows.size(), b.rows.size());
  for (std::size_t k = 0; k < a.rows.size(); ++k) {
    ASSERT_LT((a.rows[k].state - b.rows[k].state).norm(), 1e-6) << "update " << k;
  }
  ASSERT_EQ(b.drones[0].probes.size(), 2u);
  EXPECT_NEAR(b.drones[0].probes[0].value, *a.drones[0].min_obstacle_distance_m, 1e-6);
  EXPECT_EQ(b.drones[0].probes[1].value, 0.0);  // it flies at z = 1
  const std::string json = summaryJson(b);
  EXPECT_NE(json.find("\"min_point_distance_m\""), std::string::npos);
  EXPECT_NE(json.find("\"samples_below_0_9_m\": 0"), std::string::npos) << json;
}

}  // namespace
}  // namespace fleetmpc

namespace fleetmpc {
namespace {

// How far the point lies outside the box [lo, hi] (0 inside): the largest excess over the axes.
double excess(const Vec3& p, const Vec3& lo, const Vec3& hi) {
  return std::max(0.0, std::max((lo - p).maxCoeff(), (p - hi).maxCoeff()));
}

struct WallFlight {
  double plan_excess = 0.0;    ///< past the shrunk box, over every update's plan (all stages)
  double flight_excess = 0.0;  ///< past the shrunk box, over every 1 ms plant instant
  std::vector<double> max_x;   ///< per drone, over the plant instants
  int failed_updates = 0;
};

// config/arena_walls.yaml in closed loop on the embedded plant, the plans read at every update.
WallFlight flyWalls(double wall_weight) {
  Scenario sc = loadScenario(kConfig + "/arena_walls.yaml");
  sc.arena.wall_weight = wall_weight;
  FleetController c(sc.drones, {}, sc.pair_avoidance, sc.solver, {}, sc.arena);
  std::vector<SimulatedDrone> plants;
  for (const DroneSpec& d : sc.drones)
    plants.emplace_back(d.model.velocity(), 0.0, 0.0, d.initial_state);
  const Vec3 lo = sc.arena.innerMin(), hi = sc.arena.innerMax();
  const int m = static_cast<int>(sc.drones.size());
  WallFlight f;
  f.max_x.assign(m, -1e9);
  const double dt = sc.solver.sampling_period;
  const int steps = static_cast<int>(std::lround(dt / sc.plant.step));
  std::vector<Vec6> x(m);
  for (int k = 0; k * dt < sc.duration - 1e-9; ++k) {
    for (int i = 0; i < m; ++i) x[i] = plants[i].state();
    const ControlOutput& out = c.update(k * dt, x, {});
    f.failed_updates += out.hover_failsafe;
    for (int i = 0; i < m; ++i) {
      for (int stage = 0; stage <= sc.solver.stages; ++stage) {
        const double e = excess(c.predictedPosition(i, stage), lo, hi);
        f.plan_excess = std::max(f.plan_excess, e);
      }
    }
    for (int s = 0; s < steps; ++s) {
      for (int i = 0; i < m; ++i) {
        plants[i].step(out.commands[i], sc.plant.step);
        f.flight_excess = std::max(f.flight_excess, excess(plants[i].position(), lo, hi));
        f.max_x[i] = std::max(f.max_x[i], plants[i].position()[0]);
      }
    }
  }
  return f;
}

// Given drone 0 pushed towards the +x wall by drone 1's pair sigmoid and drone 4 stepping 5.3 m to
// the shrunk +x wall (config/arena_walls.yaml), when flown with the wall term at the default
// weight, then every plan stays within 5 cm of the box shrunk by the margin (measured 4.2 cm, the
// last stage of drone 4's approach) and the flight within 4 cm (measured 3.3 cm), so 0.25 m inside
// the walls; with the wall term all but off, drone 0 is pushed past the wall (3.09 m) and drone 4
// overshoots its target by 0.2 m.
TEST(ArenaWalls, PlansAndFlightsStayInsideTheWalls) {
  const WallFlight with = flyWalls(ArenaSettings{}.wall_weight);
  EXPECT_EQ(with.failed_updates, 0);
  EXPECT_LT(with.plan_excess, 0.05);
  EXPECT_LT(with.flight_excess, 0.04);
  const WallFlight without = flyWalls(1e-9);
  EXPECT_GT(without.max_x[0], 3.0);  // beyond the wall itself
  EXPECT_GT(without.max_x[4], 2.85);
  std::printf(
      "wall term: plan %.4f m, flight %.4f m past the shrunk box; without: drone 0 at "
      "x = %.3f, drone 4 at x = %.3f\n",
      with.plan_excess, with.flight_excess, without.max_x[0], without.max_x[4]);
}

}  // namespace
}  // namespace fleetmpc
