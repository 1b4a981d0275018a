// Google Benchmark of one CMSCGMRES update on the paper's scenarios, in closed loop (the plant
// advances between updates, outside the timed region). `fleetmpc bench` reports median/p99/max
// per update; this executable gives Google Benchmark's statistics and instruction counts under
// callgrind.
#include <benchmark/benchmark.h>

#include <chrono>

#include "fleetmpc/fleet/controller.hpp"
#include "fleetmpc/fleet/plant.hpp"
#include "fleetmpc/fleet/scenario.hpp"

namespace {

using namespace fleetmpc;

// mode: the scenario's solver.mode replaced (converged: the default budget and tolerance).
void closedLoopUpdate(benchmark::State& state, const char* file, SolverMode mode) {
  Scenario sc = loadScenario(std::string(FLEETMPC_CONFIG_DIR) + "/" + file);
  sc.solver.mode = mode;
  FleetController controller(sc.drones, sc.obstacles, sc.pair_avoidance, sc.solver);
  SimulatedDrone plant(sc.drones[0].model.velocity(), 0.0, 0.0, sc.drones[0].initial_state);
  std::vector<Vec6> obstacles;
  for (const ObstacleSpec& o : sc.obstacles)
    obstacles.push_back((Vec6() << o.position, o.velocity).finished());
  std::vector<Vec6> states{plant.state()};
  controller.update(0.0, states, obstacles);
  const double dt = sc.solver.sampling_period;
  const double period = sc.duration;
  int k = 0;
  for (auto _ : state) {
    state.PauseTiming();
    const double t = std::fmod(k * dt, period);
    controller.setTarget(0, sc.drones[0].targetAt(t));
    for (int s = 0; s < 100; ++s) plant.step(controller.output().commands[0], dt / 100);
    for (Vec6& o : obstacles) o.head<3>() += dt * o.tail<3>();
    states[0] = plant.state();
    ++k;
    state.ResumeTiming();
    benchmark::DoNotOptimize(controller.update(t, states, obstacles));
  }
}

BENCHMARK_CAPTURE(closedLoopUpdate, paper_square, "paper_square.yaml", SolverMode::kContinuation)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(closedLoopUpdate, paper_avoidance_moving, "paper_avoidance_moving.yaml",
                  SolverMode::kContinuation)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(closedLoopUpdate, paper_square_converged, "paper_square.yaml",
                  SolverMode::kConverged)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(closedLoopUpdate, paper_avoidance_moving_converged, "paper_avoidance_moving.yaml",
                  SolverMode::kConverged)
    ->Unit(benchmark::kMicrosecond);

// What the budget check costs: one clock read per Newton iteration.
void budgetCheck(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(std::chrono::steady_clock::now());
}
BENCHMARK(budgetCheck);

}  // namespace

BENCHMARK_MAIN();
