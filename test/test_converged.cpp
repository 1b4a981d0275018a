// Converged mode (issue 17) against the exact NMPC: the same discretised OCP solved to optimality
// at every update by reference_newton.cpp's dense Newton (all of U, X, Lambda, central-difference
// Jacobian, LU), both in closed loop on the same plant, compared update by update.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <functional>
#include <iterator>
#include <limits>

#include "fleetmpc/fleet/controller.hpp"
#include "fleetmpc/fleet/plant.hpp"
#include "fleetmpc/fleet/runner.hpp"
#include "fleetmpc/fleet/scenario.hpp"
#include "reference_newton.hpp"

namespace fleetmpc {
namespace {

using testing::ReferenceLayout;

const std::string kConfig = FLEETMPC_CONFIG_DIR;

// What a closed loop leaves per update: every drone's true position, the solver's status and
// residual; and the smallest obstacle and pair distances over the 1 ms plant instants.
struct Loop {
  std::vector<std::vector<Vec3>> positions;  // [update][drone]
  std::vector<SolveStatus> status;
  std::vector<double> residual;
  std::vector<int> iterations;
  double min_obstacle = std::numeric_limits<double>::infinity();
  double min_pair = std::numeric_limits<double>::infinity();
};

// The plant of runScenario (RK4 at plant.step, the scenario's lags and seeded noise, hover on a
// failed solve); `control` maps (t, measured states, obstacles) to the commands and whether the
// update failed.
template <class Control>
Loop closedLoop(const Scenario& sc, int updates, Control&& control) {
  const int m = static_cast<int>(sc.drones.size());
  std::vector<SimulatedDrone> plants;
  for (const DroneSpec& d : sc.drones) {
    plants.emplace_back(sc.plant.has_model ? sc.plant.model : d.model.velocity(), sc.plant.lag_z,
                        sc.plant.lag_psi, d.initial_state);
  }
  StateNoise noise(sc.plant.noise_std, sc.plant.seed);
  std::vector<Vec6> obstacles;
  for (const ObstacleSpec& o : sc.obstacles) {
    obstacles.push_back((Vec6() << o.position, o.velocity).finished());
  }
  const double dt = sc.solver.sampling_period;
  const int substeps = static_cast<int>(std::lround(dt / sc.plant.step));
  Loop loop;
  std::vector<Vec6> measured(m);
  for (int k = 0; k < updates; ++k) {
    const double t = k * dt;
    std::vector<Vec3> pos;
    for (int i = 0; i < m; ++i) {
      measured[i] = noise.apply(plants[i].state());
      pos.push_back(plants[i].position());
    }
    loop.positions.push_back(pos);
    bool hover = false;
    const std::vector<Vec4> u = control(t, measured, obstacles, &loop, &hover);
    for (int s = 0; s < substeps; ++s) {
      for (int i = 0; i < m; ++i) {
        if (hover) {
          plants[i].stepHover(sc.failsafe.hover_time_constant, dt / substeps);
        } else {
          plants[i].step(u[i], dt / substeps);
        }
      }
      for (Vec6& o : obstacles) o.head<3>() += (dt / substeps) * o.tail<3>();
      for (int i = 0; i < m; ++i) {
        for (const Vec6& o : obstacles) {
          loop.min_obstacle =
              std::min(loop.min_obstacle, (plants[i].position() - o.head<3>()).norm());
        }
        for (int j = i + 1; j < m; ++j) {
          loop.min_pair =
              std::min(loop.min_pair, (plants[i].position() - plants[j].position()).norm());
        }
      }
    }
  }
  return loop;
}

// The converged mode in the FleetController, as `fleetmpc run` flies it.
Loop convergedLoop(const Scenario& sc, int updates, const SolverSettings& s) {
  FleetController c(sc.drones, sc.obstacles, sc.pair_avoidance, s, {}, sc.arena);
  c.setHoverTimeConstant(sc.failsafe.hover_time_constant);
  return closedLoop(sc, updates,
                    [&](double t, const std::vector<Vec6>& x, const std::vector<Vec6>& obs,
                        Loop* loop, bool* hover) {
                      for (int i = 0; i < c.droneCount(); ++i) {
                        c.setTarget(i, sc.drones[i].targetAt(t));
                      }
                      const ControlOutput& out = c.update(t, x, obs);
                      loop->status.push_back(out.info.status);
                      loop->residual.push_back(out.info.residual);
                      loop->iterations.push_back(out.info.iterations);
                      *hover = out.hover_failsafe;
                      return out.commands;
                    });
}

// The exact NMPC: the controller's OCP (its targets, carrots and pair terms set by its update),
// solved by the dense reference Newton to ||F|| <= 1e-10 at the point the solver's update is made
// for, (t + dt, x0 + dt f(x0, u_0 of the previous plan)); the command is that plan's first input
// clamped to the bounds, as the controller's. Only the very first warm start comes from the
// controller's initial solve.
// With `global`, each update also minimises from detour starts (the warm start with every
// stage's u_f at +1 and at -1: around the obstacle on either side) and keeps the lowest cost V;
// `record` sees each update's point and solution.
struct ReferenceUpdate {
  double t1;
  Vec x0, z;
};
struct ReferenceOptions {
  bool global = false;
  bool stationary_only = false;  // Newton to a stationary point without the saddle test
  std::function<void(const OptimalControlProblem&, const ReferenceLayout&, const ReferenceUpdate&)>
      record;
};
Loop referenceLoop(const Scenario& sc, int updates, ReferenceOptions opt = {}) {
  SolverSettings s = sc.solver;
  s.mode = SolverMode::kContinuation;
  FleetController c(sc.drones, sc.obstacles, sc.pair_avoidance, s, {}, sc.arena);
  const OptimalControlProblem& p = c.problem();
  const ReferenceLayout layout{p.nx(), p.nu(), s.stages, s.horizon / s.stages};
  Vec z, u_prev, x0dot(p.nx());
  std::vector<int> u_offsets;
  for (const auto& b : p.blocks()) {
    if (b.model->nu() > 0) u_offsets.push_back(b.u_offset);
  }
  return closedLoop(
      sc, updates,
      [&](double t, const std::vector<Vec6>& x, const std::vector<Vec6>& obs, Loop* loop,
          bool* hover) {
        for (int i = 0; i < c.droneCount(); ++i) {
          c.setTarget(i, sc.drones[i].targetAt(t));
        }
        c.update(t, x, obs);  // sets the costs' targets; its plan is not used
        const Vec x0 = c.solver().states().head(p.nx());
        if (z.size() == 0) {
          const CmscgmresSolver& cs = c.solver();
          const int n = cs.stages(), nx = p.nx();
          z.resize(layout.size());
          z << cs.inputs(), cs.states().tail(n * nx), cs.costates().tail(n * nx);
          // The initial solve's point, (0, x0): its first input predicts x0.
          EXPECT_LE(opt.stationary_only
                        ? testing::referenceBoxStationaryPoint(p, layout, t, x0, z, 1e-10)
                        : testing::referenceBoxMinimize(p, layout, t, x0, z, 1e-10),
                    1e-8);
          u_prev = z.head(p.nu());
        }
        p.dynamics(x0, u_prev, x0dot);
        const Vec xp = x0 + s.sampling_period * x0dot;
        const double t1 = t + s.sampling_period;
        double r = opt.stationary_only
                       ? testing::referenceBoxStationaryPoint(p, layout, t1, xp, z, 1e-10)
                       : testing::referenceBoxMinimize(p, layout, t1, xp, z, 1e-10);
        EXPECT_LE(r, 1e-8) << "reference at t = " << t;
        if (opt.global) {
          double v = testing::referenceCost(p, layout, t1, xp, z);
          for (double side : {1.0, -1.0, 0.5, -0.5, 0.25, -0.25, 2.0, -2.0, 3.0, -3.0}) {
            Vec zd = z;
            for (int i = 0; i < layout.n; ++i) {
              for (int off : u_offsets) {
                if (std::abs(side) <= 1.0) zd[i * layout.nu + off + DroneModel::kUf] = side;
                if (std::abs(side) > 1.0 && i < layout.n / 2)
                  zd[i * layout.nu + off + DroneModel::kUf] = side / std::abs(side);
                if (std::abs(side) > 2.0) zd[i * layout.nu + off + DroneModel::kUs] *= 0.5;
              }
            }
            const double rd = testing::referenceBoxMinimize(p, layout, t1, xp, zd, 1e-10);
            const double vd = testing::referenceCost(p, layout, t1, xp, zd);
            if (rd <= 1e-8 && vd < v - 1e-12) {
              z = zd;
              v = vd;
              r = rd;
            }
          }
        }
        if (opt.record) opt.record(p, layout, {t1, xp, z});
        loop->status.push_back(SolveStatus::kOk);
        loop->residual.push_back(r);
        loop->iterations.push_back(0);
        *hover = false;
        u_prev = z.head(p.nu());
        std::vector<Vec4> u;
        for (int i = 0; i < c.droneCount(); ++i) {
          const DroneSpec& d = sc.drones[i];
          u.push_back(Vec4(u_prev.segment<4>(u_offsets[i])).cwiseMax(d.umin).cwiseMin(d.umax));
        }
        return u;
      });
}

struct Case {
  const char* file;
  double compare_until;  // positions compared while t < this [s]; < 0: the whole run
};

class ConvergedVsExact : public ::testing::TestWithParam<Case> {};

TEST_P(ConvergedVsExact, FollowsTheExactNmpc) {
  // Given a scenario (pair pruning off: both solve the same OCP with every pair)
  Scenario sc = loadScenario(kConfig + "/" + GetParam().file);
  sc.pair_avoidance.pruning = false;
  const int updates = static_cast<int>(std::lround(sc.duration / sc.solver.sampling_period));
  SolverSettings s = sc.solver;
  s.mode = SolverMode::kConverged;
  // When the converged mode (default budget and tolerance) and the exact NMPC fly it
  const Loop conv = convergedLoop(sc, updates, s);
  const Loop ref = referenceLoop(sc, updates);
  // Then the positions agree within 2 cm at every update (avoidance: until the first target step),
  const double until = GetParam().compare_until < 0.0 ? sc.duration : GetParam().compare_until;
  double worst = 0.0;
  int worst_k = 0;
  for (int k = 0; k < updates && k * sc.solver.sampling_period < until; ++k) {
    for (std::size_t i = 0; i < sc.drones.size(); ++i) {
      const double e = (conv.positions[k][i] - ref.positions[k][i]).norm();
      if (e > worst) {
        worst = e;
        worst_k = k;
      }
    }
  }
  EXPECT_LE(worst, 0.02) << "at t = " << worst_k * sc.solver.sampling_period;
  // every update ends at ||F|| <= 1e-6 or says inaccurate, on at most 1 % of the updates,
  int inaccurate = 0;
  for (int k = 0; k < updates; ++k) {
    const SolveStatus st = conv.status[k];
    ASSERT_TRUE(st == SolveStatus::kOk || st == SolveStatus::kInaccurate)
        << toString(st) << " at t = " << k * sc.solver.sampling_period;
    if (st == SolveStatus::kOk) {
      EXPECT_LE(conv.residual[k], s.tolerance) << "t = " << k * sc.solver.sampling_period;
    }
    inaccurate += st == SolveStatus::kInaccurate;
  }
  EXPECT_LE(inaccurate, updates / 100);
  // and the closest approaches are the exact NMPC's within 2 cm.
  if (!sc.obstacles.empty()) {
    EXPECT_NEAR(conv.min_obstacle, ref.min_obstacle, 0.02);
  }
  if (sc.drones.size() > 1) {
    EXPECT_NEAR(conv.min_pair, ref.min_pair, 0.02);
  }
  std::printf(
      "%s: worst position difference %.4f m at t = %.1f s (until %.1f s); min obstacle %.4f / %.4f "
      "m, "
      "min pair %.4f / %.4f m (converged / exact); %d inaccurate of %d\n",
      GetParam().file, worst, worst_k * sc.solver.sampling_period, until, conv.min_obstacle,
      ref.min_obstacle, conv.min_pair, ref.min_pair, inaccurate, updates);
}

// Positions are compared at every update of the whole run on all four: both solvers now leave
// saddles of the cost and reach the same minima (measured: paper_avoidance 1.3 mm, safe_avoidance
// 0.5 mm, paper_square and the swap under 0.1 mm). While both stopped at any stationary point,
// paper_avoidance parted by 0.55 m after its target step and safe_avoidance by 0.10 m after 22 s.
INSTANTIATE_TEST_SUITE_P(PaperAndSwap, ConvergedVsExact,
                         ::testing::Values(Case{"paper_square.yaml", -1.0},
                                           Case{"arena_swap4.yaml", -1.0},
                                           Case{"paper_avoidance.yaml", -1.0},
                                           Case{"safe_avoidance.yaml", -1.0}),
                         [](const ::testing::TestParamInfo<Case>& info) {
                           std::string n = info.param.file;
                           return n.substr(0, n.find('.'));
                         });

// The closest a plan z (stages 1..N) comes to the obstacle at o.
double planClearance(const ReferenceLayout& l, const Vec& z, const Vec3& o) {
  double d = std::numeric_limits<double>::infinity();
  for (int i = 0; i < l.n; ++i) {
    d = std::min(d, (z.segment<3>(l.n * l.nu + i * l.nx) - o).norm());
  }
  return d;
}

// Issue 17 quoted 0.81 m for paper_avoidance's exact NMPC; the solver and the reference passed at
// 0.17 m. Settled: the straight pass was a saddle of the single-shooting cost V, not a minimum.
TEST(ExactNmpc, PaperAvoidanceStraightPassIsASaddleTheMinimumDetours) {
  const Scenario sc = loadScenario(kConfig + "/paper_avoidance.yaml");
  const Vec3 o = sc.obstacles[0].position;
  const int updates = 30;  // the first pass, to t = 3 s
  // Given the reference as it was, Newton to a stationary point at every update: at its first
  // updates the plan straight at the obstacle is a saddle (negative curvature), and minimising V
  // downhill from it (referenceBoxMinimize) reaches a lower cost (a detour sideways)
  int saddles = 0;
  auto at_stationary = [&](const OptimalControlProblem& p, const ReferenceLayout& l,
                           const ReferenceUpdate& u) {
    const double curvature = testing::referenceFreeCurvature(p, l, u.t1, u.x0, u.z);
    if (curvature >= 0.0) return;
    ++saddles;
    Vec zm = u.z;
    ASSERT_LE(testing::referenceBoxMinimize(p, l, u.t1, u.x0, zm, 1e-10), 1e-8);
    const double vs = testing::referenceCost(p, l, u.t1, u.x0, u.z);
    const double vm = testing::referenceCost(p, l, u.t1, u.x0, zm);
    std::printf(
        "t = %.1f s: saddle V %.4f curvature %.3f clearance %.3f m; minimum V %.4f "
        "curvature %.3f clearance %.3f m\n",
        u.t1, vs, curvature, planClearance(l, u.z, o), vm,
        testing::referenceFreeCurvature(p, l, u.t1, u.x0, zm), planClearance(l, zm, o));
    EXPECT_LT(curvature, -0.1);
    EXPECT_LT(vm, vs - 0.1);
  };
  const Loop stationary = referenceLoop(sc, updates, {false, true, at_stationary});
  // and the exact NMPC, a minimiser at every update,
  double worst_curvature = std::numeric_limits<double>::infinity();
  auto at_minimum = [&](const OptimalControlProblem& p, const ReferenceLayout& l,
                        const ReferenceUpdate& u) {
    worst_curvature =
        std::min(worst_curvature, testing::referenceFreeCurvature(p, l, u.t1, u.x0, u.z));
  };
  const Loop exact = referenceLoop(sc, updates, {false, false, at_minimum});
  // and the exact NMPC taking the lowest of eleven starts per update (ten detours: every stage's,
  // or the first half's, u_f at +-1/4 .. +-1)
  const Loop multi = referenceLoop(sc, updates, {true, false, nullptr});
  std::printf(
      "first pass: stationary points %.4f m, exact NMPC %.4f m, best of eleven starts "
      "%.4f m\n",
      stationary.min_obstacle, exact.min_obstacle, multi.min_obstacle);
  EXPECT_GE(saddles, 1);
  EXPECT_NEAR(stationary.min_obstacle, 0.167, 0.01);
  // Then every plan the exact NMPC flies is a minimum, the first pass clears the obstacle centre
  // by 0.42 m (not 0.17 m, nor the 0.81 m), and no detour start finds a lower minimum
  // that passes elsewhere.
  EXPECT_GT(worst_curvature, 0.0);
  EXPECT_NEAR(exact.min_obstacle, 0.42, 0.01);
  EXPECT_NEAR(multi.min_obstacle, exact.min_obstacle, 1e-3);
}

TEST(ConvergedMode, TheScenarioKeysAreReadAndTheBudgetDefaultsTo20PercentOfThePeriod) {
  std::ifstream in(kConfig + "/paper_avoidance.yaml");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string line = "solver: {";
  ASSERT_NE(text.find(line), std::string::npos);
  const Scenario plain = parseScenario(text, "paper_avoidance.yaml");
  EXPECT_EQ(plain.solver.mode, SolverMode::kContinuation);
  EXPECT_DOUBLE_EQ(plain.solver.timeBudget(), 0.02);
  EXPECT_DOUBLE_EQ(plain.solver.tolerance, 1e-6);
  text.replace(text.find(line), line.size(),
               "solver: {mode: converged, time_budget: 0.005, tolerance: 1e-8, ");
  const Scenario sc = parseScenario(text, "paper_avoidance.yaml");
  EXPECT_EQ(sc.solver.mode, SolverMode::kConverged);
  EXPECT_DOUBLE_EQ(sc.solver.timeBudget(), 0.005);
  EXPECT_DOUBLE_EQ(sc.solver.tolerance, 1e-8);
}

TEST(ConvergedMode, ATooSmallBudgetIsInaccurateNeverOk) {
  // Given paper_square in converged mode with a budget no Newton iteration fits into (0.1 us)
  const Scenario sc = loadScenario(kConfig + "/paper_square.yaml");
  SolverSettings s = sc.solver;
  s.mode = SolverMode::kConverged;
  s.time_budget = 1e-7;
  // When it flies
  const Loop conv = convergedLoop(sc, 150, s);
  // Then no update iterates, every update above the tolerance (those after the target steps: the
  // continuation alone does not reach 1e-6) or with a plan outside the bounds says inaccurate,
  // none says ok above it, none fails.
  int inaccurate = 0;
  for (std::size_t k = 0; k < conv.status.size(); ++k) {
    EXPECT_EQ(conv.iterations[k], 0);
    const bool above = conv.residual[k] > s.tolerance;
    const SolveStatus st = conv.status[k];
    EXPECT_TRUE(st == SolveStatus::kInaccurate || (st == SolveStatus::kOk && !above))
        << toString(st) << " at t = " << k * sc.solver.sampling_period << ", residual "
        << conv.residual[k];
    inaccurate += conv.status[k] == SolveStatus::kInaccurate;
  }
  EXPECT_GE(inaccurate, 20);  // measured: 33 of 150
}

double threadCpuUs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return 1e6 * static_cast<double>(ts.tv_sec) + 1e-3 * static_cast<double>(ts.tv_nsec);
}

TEST(ConvergedMode, TheBudgetBoundsEveryUpdateNotJustTheIterationsItPredicts) {
  // Given twenty drones through the crowded centre (arena_circle20) in converged mode with a 1 ms
  // budget: the Newton iterations an update needs often do not fit, and their GMRES solves grow
  // as ||F|| falls (10 to 30 products), so the budget must cut an iteration, not only predict it
  Scenario sc = loadScenario(kConfig + "/arena_circle20.yaml");
  SolverSettings s = sc.solver;
  s.mode = SolverMode::kConverged;
  s.time_budget = 1e-3;
  const int updates = static_cast<int>(std::lround(sc.duration / sc.solver.sampling_period));
  // When it flies, each update's time measured in the thread's CPU time (a wall-clock bound
  // cannot be asserted on a shared machine: a preempted update overruns by the preemption; the
  // solver reads the wall clock, so it stops early then and uses less CPU)
  FleetController c(sc.drones, sc.obstacles, sc.pair_avoidance, s, {}, sc.arena);
  c.setHoverTimeConstant(sc.failsafe.hover_time_constant);
  std::vector<double> cpu_us;
  const Loop loop = closedLoop(sc, updates,
                               [&](double t, const std::vector<Vec6>& x,
                                   const std::vector<Vec6>& obs, Loop* l, bool* hover) {
                                 for (int i = 0; i < c.droneCount(); ++i) {
                                   c.setTarget(i, sc.drones[i].targetAt(t));
                                 }
                                 const double before = threadCpuUs();
                                 const ControlOutput& out = c.update(t, x, obs);
                                 cpu_us.push_back(threadCpuUs() - before);
                                 l->status.push_back(out.info.status);
                                 l->residual.push_back(out.info.residual);
                                 l->iterations.push_back(out.info.iterations);
                                 *hover = out.hover_failsafe;
                                 return out.commands;
                               });
  // Then the budget binds (updates stopped inaccurate; measured 19-72 of 400), and the updates
  // over the budget by more than 10 % (the controller's own work around the solver, the roll-out
  // that may straddle the end: tens of microseconds) are at most 1 %. Measured: 8-12 over 1.1 ms
  // (max 1.30 ms) with the estimate of a whole iteration from the last update's, none after (max
  // 1.01 ms).
  int inaccurate = 0, over = 0, not_iterated = 0;
  cpu_us.erase(cpu_us.begin());  // the first update's is the initial solve's (no budget)
  for (int k = 1; k < updates; ++k) {
    inaccurate += loop.status[k] == SolveStatus::kInaccurate;
    not_iterated += loop.status[k] == SolveStatus::kInaccurate && loop.iterations[k] == 0;
    over += cpu_us[k - 1] > 1.1e6 * s.time_budget;
  }
  std::vector<double> sorted = cpu_us;
  std::sort(sorted.begin(), sorted.end());
  std::printf(
      "budget 1 ms: CPU median %.0f us, p99 %.0f us, max %.0f us; %d over 1.1 ms, %d "
      "inaccurate of %d (%d without an iteration)\n",
      sorted[sorted.size() / 2], sorted[sorted.size() * 99 / 100], sorted.back(), over, inaccurate,
      updates, not_iterated);
  EXPECT_GE(inaccurate, 5);
  EXPECT_LE(over, updates / 100);
  // Nor does it stop updates it could have iterated in: an estimate of a roll-out's time inflated
  // by a preemption once stopped every update after it (measured: 227-243 inaccurate, CPU p99
  // 0.37-0.49 ms; after the fix 20-117 with p99 1.0 ms).
  EXPECT_LE(not_iterated, inaccurate / 10 + 2);
}

TEST(ConvergedMode, RunReportsTheModeIterationsAndStatus) {
  // Given paper_square in converged mode through runScenario
  Scenario sc = loadScenario(kConfig + "/paper_square.yaml");
  sc.solver.mode = SolverMode::kConverged;
  sc.solver.time_budget = 1e-7;
  // When it runs
  const RunResult r = runScenario(sc);
  // Then summary.json has the mode, the budget, the iterations and the inaccurate updates
  const std::string j = summaryJson(r);
  EXPECT_NE(j.find("\"mode\": \"converged\""), std::string::npos) << j;
  EXPECT_NE(j.find("\"time_budget_s\": 1e-07"), std::string::npos) << j;
  EXPECT_NE(j.find("\"newton_iterations\""), std::string::npos) << j;
  ASSERT_TRUE(r.status_counts.count("inaccurate"));
  EXPECT_GT(r.status_counts.at("inaccurate"), 0);
  // and an inaccurate update is flown (no hover, no reset): every drone still arrives.
  EXPECT_TRUE(r.drones[0].arrived);
}

TEST(ConvergedMode, ADivergedUpdateHoversInRunAsInServe) {
  // Given paper_square in converged mode whose divergence threshold every step update exceeds
  Scenario sc = loadScenario(kConfig + "/paper_square.yaml");
  sc.solver.mode = SolverMode::kConverged;
  sc.solver.divergence_residual = 1e-6;
  sc.solver.time_budget = 1e-7;  // no Newton iteration brings it under
  sc.duration = 10.0;
  // When it runs
  const RunResult r = runScenario(sc);
  // Then the diverged updates are counted and flown as the hover fallback (zero commands, the
  // plant's own hover): the drone never leaves its start for the 2 m target.
  ASSERT_TRUE(r.status_counts.count("diverged"));
  EXPECT_GT(r.status_counts.at("diverged"), 0);
  double moved = 0.0;
  const Vec3 start = sc.drones[0].initial_state.head<3>();
  for (const TrajectoryRow& row : r.rows) {
    moved = std::max(moved, (row.state.head<3>() - start).norm());
    if (row.t > 8.4) {
      EXPECT_EQ(row.u.norm(), 0.0) << "t = " << row.t;
    }
  }
  EXPECT_LT(moved, 0.1);
}

}  // namespace
}  // namespace fleetmpc
