// What the map term costs in time, on the same work. A map scenario runs 30 s of its closed loop;
// then its problem and the same problem less its MapAvoidanceCost (the same blocks, other terms
// and pair set) are timed on
// - solverUpdatePaired: one solver update at that time and state, from the same converged start
//   each time, at the paper's fixed kmax (gmres_tolerance 0: every variant runs the same GMRES
//   iterations, checked), with the map term, with it evaluated anew in the GMRES products
//   (linearized_products off) and without it, interleaved update by update: the ratio to the
//   update without is what the term adds to an update;
// - horizonPass: one pass of the dynamics and the Hamiltonian gradient over the horizon (what
//   every GMRES product repeats; the solver's residualNorm), on the predicted trajectory: the
//   term's share of that pass bounds its share of an update from above (the GMRES vector work
//   does not depend on it);
// - mapTermPass: the map term alone over the same predicted trajectory (its stage-batched
//   gradient over all drones and stages, as one horizon pass calls it): the term's cost per pass,
//   for changes to the term itself (counter points: drones x stages).
// tools/bench_map_term.sh runs it and prints the ratios.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <optional>
#include <stdexcept>
#include <vector>

#include "fleetmpc/core/solver_test_access.hpp"
#include "fleetmpc/fleet/controller.hpp"
#include "fleetmpc/fleet/plant.hpp"
#include "fleetmpc/fleet/scenario.hpp"
#include "fleetmpc/mapping/map_avoidance_cost.hpp"
#include "map_scenario.hpp"

namespace {

using namespace fleetmpc;

/// The same problem without its map term.
std::unique_ptr<OptimalControlProblem> withoutMapTerm(const OptimalControlProblem& p) {
  auto q = std::make_unique<OptimalControlProblem>();
  for (const auto& b : p.blocks()) q->addBlock(b.model);
  int dropped = 0;
  for (const CostTermPtr& c : p.costs()) {
    if (dynamic_cast<const MapAvoidanceCost*>(c.get())) {
      ++dropped;
    } else {
      q->addCost(c);
    }
  }
  if (dropped == 0) throw std::logic_error("withoutMapTerm: the problem has no map term");
  return q;
}

/// A map scenario's controller after `seconds` of closed loop on the embedded plant (exact model).
struct ScenarioAfter {
  Scenario scenario;
  std::unique_ptr<FleetController> controller;
  /// The controller's problem less its map term.
  std::unique_ptr<OptimalControlProblem> without_map;
  double t = 0.0;

  const OptimalControlProblem* problem(bool with_map) const {
    return with_map ? &controller->problem() : without_map.get();
  }

  ScenarioAfter(const std::string& file, double seconds) {
    const std::string path = std::string(FLEETMPC_CONFIG_DIR) + "/" + file;
    scenario = loadScenario(path);
    const std::optional<ScenarioMap> map = loadScenarioMap(path);
    if (!map) throw std::invalid_argument(path + " has no map: section");
    RunOptions opt;
    addMapToRun(*map, &opt);
    const Scenario& sc = scenario;
    controller = std::make_unique<FleetController>(sc.drones, sc.obstacles, sc.pair_avoidance,
                                                   sc.solver, opt.drone_costs);
    std::vector<SimulatedDrone> plants;
    std::vector<Vec6> states;
    for (const DroneSpec& d : sc.drones) {
      plants.emplace_back(d.model.velocity(), 0.0, 0.0, d.initial_state);
      states.push_back(d.initial_state);
    }
    const double dt = sc.solver.sampling_period;
    const int updates = static_cast<int>(seconds / dt);
    for (int k = 0; k < updates; ++k) {
      t = k * dt;
      for (std::size_t i = 0; i < plants.size(); ++i) {
        controller->setTarget(static_cast<int>(i), sc.drones[i].targetAt(t));
      }
      controller->update(t, states, {});
      for (std::size_t i = 0; i < plants.size(); ++i) {
        for (int s = 0; s < 100; ++s) plants[i].step(controller->output().commands[i], dt / 100);
        states[i] = plants[i].state();
      }
    }
    without_map = withoutMapTerm(controller->problem());
  }
};

void horizonPass(benchmark::State& state, const char* file, bool with_map) {
  const ScenarioAfter run(file, 30.0);
  const OptimalControlProblem* problem = run.problem(with_map);
  // The solver's own pass (residualNorm: the dynamics forward, the stage-batched terms, the
  // Hamiltonian gradient backward) at the controller's solution; it changes nothing it reads.
  CmscgmresSolver solver(problem, run.scenario.solver);
  const CmscgmresSolver& solved = run.controller->solver();
  SolverTestAccess::inputs(solver) = solved.inputs();
  SolverTestAccess::states(solver) = solved.states();
  SolverTestAccess::costates(solver) = solved.costates();
  const Vec x0 = solved.states().head(problem->nx());
  for (auto _ : state) benchmark::DoNotOptimize(SolverTestAccess::residualNorm(solver, run.t, x0));
  state.counters["drones"] = run.controller->droneCount();
}

void mapTermPass(benchmark::State& state, const char* file) {
  const ScenarioAfter run(file, 30.0);
  const OptimalControlProblem& problem = run.controller->problem();
  const MapAvoidanceCost* term = nullptr;
  for (const CostTermPtr& c : problem.costs()) {
    if (const auto* m = dynamic_cast<const MapAvoidanceCost*>(c.get())) term = m;
  }
  const CmscgmresSolver& solved = run.controller->solver();
  // The predicted states of stages 1..N-1 (the stage-batched terms' stages in a pass, the
  // terminal cost having its own), as the solver lays them out.
  const int nx = problem.nx(), stages = run.scenario.solver.stages - 1;
  const Vec xs = solved.states().segment(nx, nx * stages);
  Vec gxs = Vec::Zero(xs.size());
  const double dtau = run.scenario.solver.horizon / stages;
  for (auto _ : state) {
    term->addStateGradientOverStages(run.t + dtau, dtau, xs.data(), nx, stages, gxs.data());
    benchmark::DoNotOptimize(gxs.data());
    benchmark::ClobberMemory();
  }
  state.counters["points"] = double(stages) * term->positionOffsets().size();
}

/// One solver update at the scenario's state after 30 s, from the same converged start each time,
/// with the paper's fixed kmax (gmres_tolerance 0) so that every variant does the same number of
/// GMRES iterations (counters gmres_iterations_*; no corrector runs). The variants interleaved
/// update by update, so that all see the same host (on
/// these VMs the speed drifts by 10-20 % between benchmark runs a minute apart): each iteration
/// times one update with the map term, one with it but its products evaluated anew
/// (SolverSettings::linearized_products off, the baseline of the linearisation) and one
/// without it, from the same start; the counters are their medians and the medians of the
/// iterations' ratios to the update without the term. Its time is the three updates'.
void solverUpdatePaired(benchmark::State& state, const char* file) {
  const ScenarioAfter run(file, 30.0);
  struct Variant {
    std::unique_ptr<CmscgmresSolver> solver;
    Vec u, x, lambda;
    std::vector<double> us;
  };
  const Vec x0 = run.controller->solver().states().head(run.controller->problem().nx());
  Variant v[3];  // with the map term, with it evaluated anew in the products, without it
  for (int i = 0; i < 3; ++i) {
    SolverSettings settings = run.scenario.solver;
    settings.gmres_tolerance = 0.0;  // kmax iterations in all three
    settings.linearized_products = i != 1;
    v[i].solver = std::make_unique<CmscgmresSolver>(run.problem(i != 2), settings);
    SolverTestAccess::inputs(*v[i].solver) = run.controller->solver().inputs();
    v[i].solver->initialize(run.t, x0);
    v[i].u = v[i].solver->inputs();
    v[i].x = v[i].solver->states();
    v[i].lambda = v[i].solver->costates();
    v[i].us.reserve(1 << 20);
  }
  std::vector<double> ratio, ratio_anew;
  int iterations[3], last_iterations = 0;
  ratio.reserve(1 << 20);
  ratio_anew.reserve(1 << 20);
  for (auto _ : state) {
    double us[3];
    for (int i = 0; i < 3; ++i) {
      state.PauseTiming();
      SolverTestAccess::inputs(*v[i].solver) = v[i].u;
      SolverTestAccess::states(*v[i].solver) = v[i].x;
      SolverTestAccess::costates(*v[i].solver) = v[i].lambda;
      state.ResumeTiming();
      const auto start = std::chrono::steady_clock::now();
      const SolveInfo info = v[i].solver->update(run.t, x0);
      us[i] = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - start)
                  .count();
      if (info.status != SolveStatus::kOk) state.SkipWithError("an update failed");
      v[i].us.push_back(us[i]);
      iterations[i] = info.gmres_iterations + 100 * info.correctors;
      if (i == 0) last_iterations = info.gmres_iterations;
    }
    if (iterations[0] != iterations[1] || iterations[0] != iterations[2]) {
      state.SkipWithError("the variants ran different GMRES iterations or correctors");
    }
    ratio.push_back(us[0] / us[2]);
    ratio_anew.push_back(us[1] / us[2]);
  }
  const auto median = [](std::vector<double> a) {
    if (a.empty()) return 0.0;
    std::nth_element(a.begin(), a.begin() + a.size() / 2, a.end());
    return a[a.size() / 2];
  };
  state.counters["with_us"] = median(v[0].us);
  state.counters["anew_us"] = median(v[1].us);
  state.counters["without_us"] = median(v[2].us);
  state.counters["ratio"] = median(ratio);
  state.counters["ratio_anew"] = median(ratio_anew);
  state.counters["drones"] = run.controller->droneCount();
  state.counters["gmres_iterations"] = last_iterations;
}

BENCHMARK_CAPTURE(solverUpdatePaired, paper_avoidance_map, "paper_avoidance_map.yaml")
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(solverUpdatePaired, factory_map, "factory_map.yaml")
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(mapTermPass, paper_avoidance_map, "paper_avoidance_map.yaml");
BENCHMARK_CAPTURE(mapTermPass, factory_map, "factory_map.yaml");
BENCHMARK_CAPTURE(horizonPass, paper_avoidance_map_with_map, "paper_avoidance_map.yaml", true);
BENCHMARK_CAPTURE(horizonPass, paper_avoidance_map_without, "paper_avoidance_map.yaml", false);
BENCHMARK_CAPTURE(horizonPass, factory_map_with_map, "factory_map.yaml", true);
BENCHMARK_CAPTURE(horizonPass, factory_map_without, "factory_map.yaml", false);

}  // namespace

BENCHMARK_MAIN();
