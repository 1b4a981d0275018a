// The solver update allocates nothing: the global operator new is counted around it.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <string>

#include "fleetmpc/core/cmscgmres.hpp"
#include "fleetmpc/fleet/controller.hpp"
#include "fleetmpc/fleet/scenario.hpp"

#include "allocation_counter.hpp"

using fleetmpc::test_support::g_allocations;

namespace fleetmpc {
namespace {

DroneSpec drone(const Vec6& start, const Vec6& target) {
  DroneSpec d;
  d.initial_state = start;
  d.targets = {{0.0, target}};
  return d;
}

class SolverUpdateAllocations : public ::testing::TestWithParam<SolverMode> {};

TEST_P(SolverUpdateAllocations, AllocatesNothing) {
  // Given an initialised controller with one drone and a moving obstacle carried as states, in
  // either mode (converged: Newton iterations with their line searches in every update)
  Vec6 start, target;
  start << -1, 1, 1, 0, 0, 0;
  target << 1, -1, 1, 0.5, 0, 0;
  ObstacleSpec obstacle;
  obstacle.position = Vec3(0, 0, 1);
  obstacle.velocity = Vec3(0.1, 0, 0);
  // (one thread and two: the drone and the obstacle are the two threads' blocks, the avoidance
  // term between them is evaluated between the passes)
  for (const int threads : {1, 2}) {
    SCOPED_TRACE("threads " + std::to_string(threads));
    SolverSettings settings;
    settings.mode = GetParam();
    settings.time_budget = 1.0;  // never the limit: the iterations run to the tolerance
    settings.threads = threads;
    FleetController controller({drone(start, target)}, {obstacle}, PairAvoidanceSettings{},
                               settings);
    Vec6 obs;
    obs << obstacle.position, obstacle.velocity;
    std::vector<Vec6> states{start}, obstacles{obs};
    controller.update(0.0, states, obstacles);  // first call initialises (allowed to allocate)
    Vec x0(12);
    x0 << start, obs;
    auto& solver = const_cast<CmscgmresSolver&>(controller.solver());
    // When 200 updates run, including a saturating target step
    const long before = g_allocations.load();
    SolveInfo info;
    int iterations = 0;
    for (int k = 1; k <= 200; ++k) {
      x0[0] += 0.001;
      info = solver.update(0.1 * k, x0);
      iterations += info.iterations;
    }
    const long during = g_allocations.load() - before;
    // Then none of them allocated
    EXPECT_EQ(during, 0);
    EXPECT_EQ(info.status, SolveStatus::kOk);
    if (GetParam() == SolverMode::kConverged) {
      EXPECT_GT(iterations, 0);
    }
  }
}

INSTANTIATE_TEST_SUITE_P(BothModes, SolverUpdateAllocations,
                         ::testing::Values(SolverMode::kContinuation, SolverMode::kConverged),
                         [](const ::testing::TestParamInfo<SolverMode>& i) {
                           return std::string(toString(i.param));
                         });

TEST(Allocations, ConvergedSaddleEscapeAllocatesNothing) {
  // Given paper_avoidance in converged mode: its first updates stop at a saddle of the cost (the
  // plan straight at the obstacle) and leave it by the Lanczos curvature test and a descent
  Scenario sc = loadScenario(std::string(FLEETMPC_CONFIG_DIR) + "/paper_avoidance.yaml");
  sc.solver.mode = SolverMode::kConverged;
  sc.solver.time_budget = 1.0;
  FleetController controller(sc.drones, sc.obstacles, sc.pair_avoidance, sc.solver, {}, sc.arena);
  controller.setTarget(0, sc.drones[0].targetAt(0.0));
  Vec6 obs;
  obs << sc.obstacles[0].position, sc.obstacles[0].velocity;
  Vec6 x = sc.drones[0].initial_state;
  std::vector<Vec6> states{x}, obstacles{obs};
  controller.update(0.0, states, obstacles);  // first call initialises (allowed to allocate)
  // When the next updates run (the drone moved along the plan's first input)
  const long before = g_allocations.load();
  int iterations = 0;
  for (int k = 1; k <= 5; ++k) {
    states[0].head<3>() += 0.1 * states[0].segment<3>(3);
    states[0].segment<2>(3) += 0.1 * 1.458 * controller.output().commands[0].head<2>();
    iterations += controller.update(0.1 * k, states, obstacles).info.iterations;
  }
  // Then none of them allocated
  EXPECT_EQ(g_allocations.load() - before, 0);
  EXPECT_GT(iterations, 0);
}

TEST(Allocations, ConvergedFleetAllocatesNothing) {
  // Given arena_swap4 in converged mode: four drones and their pair terms, the Newton iterations
  // and the saddle test on the stacked problem
  Scenario sc = loadScenario(std::string(FLEETMPC_CONFIG_DIR) + "/arena_swap4.yaml");
  sc.solver.mode = SolverMode::kConverged;
  sc.solver.time_budget = 1.0;
  FleetController controller(sc.drones, sc.obstacles, sc.pair_avoidance, sc.solver, {}, sc.arena);
  std::vector<Vec6> states, obstacles;
  for (std::size_t i = 0; i < sc.drones.size(); ++i) {
    states.push_back(sc.drones[i].initial_state);
    controller.setTarget(static_cast<int>(i), sc.drones[i].targetAt(0.0));
  }
  controller.update(0.0, states, obstacles);  // first call initialises (allowed to allocate)
  // When 40 updates run, the drones moving along their plans' first inputs into the crossing
  const long before = g_allocations.load();
  int iterations = 0, gmres = 0;
  for (int k = 1; k <= 40; ++k) {
    for (std::size_t i = 0; i < states.size(); ++i) {
      states[i].head<3>() += 0.1 * states[i].segment<3>(3);
      states[i].segment<2>(3) += 0.1 * controller.output().commands[i].head<2>();
    }
    const auto info = controller.update(0.1 * k, states, obstacles).info;
    iterations += info.iterations;
    gmres += info.gmres_iterations;
  }
  // Then none of them allocated, and they iterated
  EXPECT_EQ(g_allocations.load() - before, 0);
  EXPECT_GT(iterations, 40);
  EXPECT_GT(gmres, 0);
}

TEST(Allocations, ControllerUpdateAllocatesNothing) {
  Vec6 start, target;
  start << -1, 1, 1, 0, 0, 0;
  target << 1, -1, 1, 0.5, 0, 0;
  for (const char* method : {"dummy", "saturation"}) {
    DroneSpec d = drone(start, target);
    d.bound_method = method;
    FleetController controller({d}, {}, PairAvoidanceSettings{}, SolverSettings{});
    std::vector<Vec6> states{start}, none;
    controller.update(0.0, states, none);
    const long before = g_allocations.load();
    for (int k = 1; k <= 50; ++k) {
      states[0][0] += 0.01;
      controller.setTarget(0, k % 2 ? target : start);
      controller.update(0.1 * k, states, none);
    }
    EXPECT_EQ(g_allocations.load() - before, 0) << method;
  }
}

TEST(Allocations, FleetUpdateAllocatesNothingAtFixedSizeAndOnlyWhenTheSizeChanges) {
  // Given five drones converging (pair terms, right-hand rule, pruning, a corrector), with one
  // thread, two (the pool's threads are started with the solver, not in an update) and two
  // without the right-hand rule (the pair sigmoid linearised over stages on both threads)
  for (const int threads : {1, 2, -2}) {
    SCOPED_TRACE("threads " + std::to_string(threads));
    PairAvoidanceSettings pairs;
    pairs.sigmoid = {8.0, 30.0, 1.0};
    pairs.lateral_bias = threads > 0 ? 2.0 : 0.0;
    pairs.approach_distance = 1.5;
    SolverSettings settings;
    settings.max_correctors = 1;
    settings.threads = std::abs(threads);
    std::vector<DroneSpec> fleet;
    std::vector<Vec6> states;
    for (int i = 0; i < 5; ++i) {
      const double a = 2.0 * M_PI * i / 5;
      Vec6 start, goal;
      start << 3 * std::cos(a), 3 * std::sin(a), 1.5, 0, 0, 0;
      goal << -start.head<3>(), 0, 0, 0;
      fleet.push_back(drone(start, goal));
      fleet.back().id = i;
      states.push_back(start);
    }
    std::vector<DroneSpec> four(fleet.begin(), fleet.begin() + 4);
    std::vector<Vec6> four_states(states.begin(), states.begin() + 4);
    FleetController controller(four, {}, pairs, settings);
    auto fly = [&](std::vector<Vec6>& xs, int from, int to) {
      for (int k = from; k < to; ++k) {
        const ControlOutput& out = controller.update(0.1 * k, xs, {});
        for (std::size_t i = 0; i < xs.size(); ++i)
          xs[i].segment<2>(0) += 0.1 * out.commands[i].head<2>();
      }
    };
    fly(four_states, 0, 1);  // initialises
    long before = g_allocations.load();
    fly(four_states, 1, 40);
    EXPECT_EQ(g_allocations.load() - before, 0) << "at M = 4";
    // When a fifth drone joins, resizing allocates; the following updates do not.
    before = g_allocations.load();
    controller.addDrone(fleet[4]);
    four_states.push_back(states[4]);
    fly(four_states, 40, 41);
    EXPECT_GT(g_allocations.load() - before, 0);
    before = g_allocations.load();
    fly(four_states, 41, 80);
    EXPECT_EQ(g_allocations.load() - before, 0) << "at M = 5";
    EXPECT_EQ(controller.output().info.status, SolveStatus::kOk);
  }
}

TEST(Allocations, CounterSeesAllocations) {  // the counter itself works
  const long before = g_allocations.load();
  Vec* volatile v = new Vec(100);
  v->setZero();
  delete v;
  EXPECT_GE(g_allocations.load() - before, 2);
}

}  // namespace
}  // namespace fleetmpc
