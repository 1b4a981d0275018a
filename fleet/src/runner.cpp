#include "fleetmpc/fleet/runner.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "fleetmpc/fleet/controller.hpp"
#include "fleetmpc/fleet/plant.hpp"

namespace fleetmpc {
namespace {

constexpr double kSettleRadius = 0.05;  // [m], summary.json "settle_s"

// Follows one drone through its target phases on the 1 ms plant samples.
class PhaseTracker {
 public:
  explicit PhaseTracker(const DroneSpec& d) {
    for (std::size_t k = 0; k < d.targets.size(); ++k) {
      const TargetChange& tc = d.targets[k];
      // The initial "keep position" phase of Table I is not a step; every other target is.
      if (k == 0 && (tc.state.head<3>() - d.initial_state.head<3>()).norm() < 1e-9) continue;
      Phase p;
      p.t = tc.t;
      p.target = tc.state;
      p.end =
          k + 1 < d.targets.size() ? d.targets[k + 1].t : std::numeric_limits<double>::infinity();
      phases_.push_back(p);
    }
  }

  void sample(double t, const Vec3& pos) {
    for (Phase& p : phases_) {
      if (t + 1e-9 < p.t || t + 1e-9 >= p.end) continue;
      const Vec3 target = p.target.head<3>();
      if (!p.started) {
        p.started = true;
        p.start_pos = pos;
      }
      const double err = (pos - target).norm();
      if (err >= kSettleRadius) p.last_violation = t;
      p.last_err = err;
      const Vec3 step = target - p.start_pos;
      if (step.norm() > 1e-6) {
        p.overshoot = std::max(p.overshoot, (pos - target).dot(step.normalized()));
      }
      p.last_t = t;
    }
  }

  std::vector<PhaseSummary> summaries(double sample_step) const {
    std::vector<PhaseSummary> out;
    for (const Phase& p : phases_) {
      if (!p.started) continue;
      PhaseSummary s;
      s.t = p.t;
      s.target << p.target[0], p.target[1], p.target[2], p.target[3];
      s.final_err_m = p.last_err;
      s.overshoot_m = p.overshoot;
      if (p.last_err < kSettleRadius) {
        s.settle_s = p.last_violation < 0 ? 0.0 : p.last_violation + sample_step - p.t;
      }
      out.push_back(s);
    }
    return out;
  }

 private:
  struct Phase {
    double t = 0.0, end = 0.0;
    Vec6 target;
    bool started = false;
    Vec3 start_pos = Vec3::Zero();
    double last_violation = -1.0, last_err = 0.0, overshoot = 0.0, last_t = 0.0;
  };
  std::vector<Phase> phases_;
};

}  // namespace

Percentiles percentiles(std::vector<double> v) {
  Percentiles p;
  if (v.empty()) return p;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  auto rank = [&](double q) {
    return v[std::min(n - 1, static_cast<std::size_t>(std::ceil(q * n)) - 1)];
  };
  p.median = n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
  p.p95 = rank(0.95);
  p.p99 = rank(0.99);
  p.max = v.back();
  return p;
}

RunResult runScenario(const Scenario& scenario, const RunOptions& opt) {
  Scenario sc = scenario;
  sc.validate();
  const int m = static_cast<int>(sc.drones.size());
  const int n_obs = static_cast<int>(sc.obstacles.size());
  FleetController controller(sc.drones, sc.obstacles, sc.pair_avoidance, sc.solver, opt.drone_costs,
                             sc.arena);
  controller.setHoverTimeConstant(sc.failsafe.hover_time_constant);
  const std::size_t n_probes = opt.probes.size();
  std::vector<double> probe_values(m * n_probes);
  for (int i = 0; i < m; ++i) {
    for (std::size_t p = 0; p < n_probes; ++p) {
      probe_values[i * n_probes + p] = opt.probes[p].reduce == PositionProbe::Reduce::kMin
                                           ? std::numeric_limits<double>::infinity()
                                           : 0.0;
    }
  }
  std::vector<SimulatedDrone> plants;
  std::vector<PhaseTracker> trackers;
  for (const DroneSpec& d : sc.drones) {
    plants.emplace_back(sc.plant.has_model ? sc.plant.model : d.model.velocity(), sc.plant.lag_z,
                        sc.plant.lag_psi, d.initial_state);
    trackers.emplace_back(d);
  }
  StateNoise noise(sc.plant.noise_std, sc.plant.seed);
  std::vector<Vec6> obstacles(n_obs);
  for (int j = 0; j < n_obs; ++j) {
    obstacles[j] << sc.obstacles[j].position, sc.obstacles[j].velocity;
  }

  RunResult r;
  r.scenario = sc.name;
  r.dt = sc.solver.sampling_period;
  r.solver_mode = toString(sc.solver.mode);
  r.time_budget_s = sc.solver.timeBudget();
  for (const ObstacleSpec& o : sc.obstacles) r.obstacle_keep_out_m.push_back(o.sigmoid.d);
  r.warnings = sc.warnings;
  ClosestPair closest;
  closest.distance_m = std::numeric_limits<double>::infinity();
  double interval_min = std::numeric_limits<double>::infinity();
  if (m > 1) r.keep_out_m = sc.pair_avoidance.sigmoid.d;
  // Arrival: the last plant instant each drone was outside kArrivalRadius of its final target.
  std::vector<double> last_away(m, -1.0);
  const int substeps = static_cast<int>(std::lround(r.dt / sc.plant.step));
  const double step = r.dt / substeps;
  const int updates =
      opt.updates > 0 ? opt.updates : static_cast<int>(std::lround(sc.duration / r.dt));
  r.drones.resize(m);
  std::vector<double> min_obs(m, std::numeric_limits<double>::infinity());
  // Each drone's closest approach to any other (the per-drone rows of fleets of any size).
  std::vector<double> min_sep(m, std::numeric_limits<double>::infinity());
  std::vector<int> nearest(m, -1);
  for (int i = 0; i < m; ++i) r.drones[i].id = sc.drones[i].id;

  auto sample = [&](double t) {
    for (int i = 0; i < m; ++i) {
      const Vec3 p = plants[i].position();
      trackers[i].sample(t, p);
      for (int j = 0; j < n_obs; ++j) {
        min_obs[i] = std::min(min_obs[i], (p - obstacles[j].head<3>()).norm());
      }
      for (std::size_t q = 0; q < n_probes; ++q) {
        double& acc = probe_values[i * n_probes + q];
        const double v = opt.probes[q].sample(p);
        acc = opt.probes[q].reduce == PositionProbe::Reduce::kMin ? std::min(acc, v) : acc + v;
      }
      if ((p - sc.drones[i].targets.back().state.head<3>()).norm() >= kArrivalRadius) {
        last_away[i] = t;
      }
      for (int j = i + 1; j < m; ++j) {
        const double dist = (p - plants[j].position()).norm();
        interval_min = std::min(interval_min, dist);
        if (dist < closest.distance_m) closest = {sc.drones[i].id, sc.drones[j].id, t, dist};
        if (dist < min_sep[i]) {
          min_sep[i] = dist;
          nearest[i] = sc.drones[j].id;
        }
        if (dist < min_sep[j]) {
          min_sep[j] = dist;
          nearest[j] = sc.drones[i].id;
        }
      }
    }
  };
  sample(0.0);

  std::vector<Vec6> measured(m);
  // Braking-safe plans (fleets): drones whose braking paths would meet hover instead, as the
  // manager commands them; the plant then runs the drone's own hover.
  BrakingSafetyCheck braking(sc.failsafe);
  braking.reserve(m);
  std::vector<const DroneModel*> models;
  for (int i = 0; i < m; ++i) models.push_back(&controller.droneModel(i));
  std::vector<Vec4> commands(m);
  std::vector<char> brake(m, 0), unsafe(m, 0);
  int unsafe_run = 0;  ///< updates in a row with an unsafe plan
  const bool check_braking = m > 1 && sc.failsafe.braking_check;
  r.braking_min_clearance_m = std::numeric_limits<double>::infinity();
  double next_progress = opt.progress_every;
  for (int k = 0; k < updates; ++k) {
    const double t = k * r.dt;
    for (int i = 0; i < m; ++i) {
      measured[i] = noise.apply(plants[i].state());
      const Vec6& target = sc.drones[i].targetAt(t);
      controller.setTarget(i, opt.track ? opt.track(i, t, measured[i], target) : target);
    }
    if (opt.before_update) opt.before_update(k, controller);
    const ControlOutput& out = controller.update(t, measured, obstacles);
    if (k == 0) {
      r.init_us = controller.initInfo().solve_time_us;
      r.init_residual = controller.initInfo().residual;
    }
    r.solve_us.push_back(out.info.solve_time_us);
    r.active_pairs.push_back(out.active_pairs);
    r.residual.push_back(out.info.residual);
    r.gmres_iterations.push_back(out.info.gmres_iterations);
    r.newton_iterations.push_back(out.info.iterations);
    ++r.status_counts[toString(out.info.status)];
    commands = out.commands;
    std::fill(brake.begin(), brake.end(), 0);
    if (check_braking) {
      const int n = braking.apply(models, measured, &commands, &brake, nullptr, 0);
      r.braking_commands += n;
      r.updates_with_braking += n > 0;
      r.braking_min_clearance_m = std::min(r.braking_min_clearance_m, braking.minClearance());
      if (n > 0) controller.setAppliedCommands(commands);  // the braked drones hover
    }
    if (opt.plan_check) {
      std::fill(unsafe.begin(), unsafe.end(), 0);
      opt.plan_check(t, controller, out, &unsafe);
      // A plan that stays unsafe is a bad local solution the continuation keeps following:
      // after kUnsafeUpdates in a row the next update starts again from the braking guess.
      constexpr int kUnsafeUpdates = 3;
      const bool any = std::find(unsafe.begin(), unsafe.end(), 1) != unsafe.end();
      unsafe_run = any ? unsafe_run + 1 : 0;
      if (unsafe_run >= kUnsafeUpdates) {
        controller.dropWarmStart();
        unsafe_run = 0;
      }
      for (int i = 0; i < m; ++i) {
        if (!unsafe[i]) continue;
        // The drone's own hover, as the braking check and the service's brake mode command it.
        brake[i] = 1;
        commands[i].setZero();
        ++r.drones[i].plan_unsafe_updates;
      }
    }
    for (int i = 0; i < m; ++i) {
      DroneSummary& ds = r.drones[i];
      ds.max_abs_u = std::max(ds.max_abs_u, commands[i].cwiseAbs().maxCoeff());
      const Vec4 excess =
          (out.raw_inputs[i] - sc.drones[i].umax).cwiseMax(sc.drones[i].umin - out.raw_inputs[i]);
      ds.max_bound_violation = std::max(ds.max_bound_violation, excess.maxCoeff());
      const Vec6& ref = sc.drones[i].targetAt(t);
      r.rows.push_back({t, sc.drones[i].id, plants[i].state(), commands[i], ref.head<4>(),
                        out.info.solve_time_us, out.info.residual});
    }
    for (int j = 0; j < n_obs; ++j) r.obstacle_rows.emplace_back(t, j, obstacles[j].head<3>());
    for (int s = 0; s < substeps; ++s) {
      for (int i = 0; i < m; ++i) {
        if (brake[i] || out.hover_failsafe) {
          plants[i].stepHover(sc.failsafe.hover_time_constant, step);
        } else {
          plants[i].step(commands[i], step);
        }
      }
      for (int j = 0; j < n_obs; ++j) obstacles[j].head<3>() += step * obstacles[j].tail<3>();
      sample(t + (s + 1) * step);
    }
    if (m > 1) {
      r.min_separation_per_update.push_back(interval_min);
      interval_min = std::numeric_limits<double>::infinity();
    }
    if (opt.progress && (k + 1) * r.dt >= next_progress - 1e-9) {
      opt.progress((k + 1) * r.dt, updates * r.dt);
      next_progress += opt.progress_every;
    }
  }
  r.updates = updates;
  if (m > 1) r.closest_pair = closest;
  for (int i = 0; i < m; ++i) {
    r.drones[i].phases = trackers[i].summaries(step);
    const double end = updates * r.dt;
    r.drones[i].arrived = last_away[i] < end - 0.5 * step;
    for (std::size_t q = 0; q < n_probes; ++q) {
      r.drones[i].probes.push_back({opt.probes[q].key, probe_values[i * n_probes + q],
                                    opt.probes[q].reduce == PositionProbe::Reduce::kSum});
    }
    if (r.drones[i].arrived) r.drones[i].arrival_s = last_away[i] < 0.0 ? 0.0 : last_away[i] + step;
    if (n_obs > 0) r.drones[i].min_obstacle_distance_m = min_obs[i];
    if (m > 1) {
      r.drones[i].min_separation_m = min_sep[i];
      r.drones[i].nearest_drone = nearest[i];
    }
  }
  return r;
}

std::string summaryJson(const RunResult& r) {
  using nlohmann::ordered_json;
  auto opt = [](const std::optional<double>& v) {
    return v ? ordered_json(*v) : ordered_json(nullptr);
  };
  const Percentiles t = percentiles(r.solve_us), res = percentiles(r.residual);
  ordered_json j;
  j["scenario"] = r.scenario;
  j["updates"] = r.updates;
  j["dt"] = r.dt;
  j["solve_us"] = {{"median", t.median}, {"p99", t.p99}, {"max", t.max}};
  j["init"] = {{"solve_us", r.init_us}, {"residual", r.init_residual}};
  j["residual"] = {{"median", res.median}, {"p95", res.p95}, {"max", res.max}};
  const Percentiles its =
      percentiles(std::vector<double>(r.newton_iterations.begin(), r.newton_iterations.end()));
  j["solver"] = {
      {"mode", r.solver_mode},
      {"time_budget_s",
       r.solver_mode == "converged" ? ordered_json(r.time_budget_s) : ordered_json(nullptr)},
      {"newton_iterations", {{"median", its.median}, {"p95", its.p95}, {"max", its.max}}}};
  if (!r.obstacle_keep_out_m.empty()) j["obstacle_keep_out_m"] = r.obstacle_keep_out_m;
  if (r.keep_out_m) {
    j["keep_out_m"] = *r.keep_out_m;
    j["min_separation_m"] = r.closest_pair->distance_m;
    j["closest_pair"] = {r.closest_pair->drone_a, r.closest_pair->drone_b, r.closest_pair->t};
    ordered_json b;
    b["commands_replaced"] = r.braking_commands;
    b["updates"] = r.updates_with_braking;
    b["min_clearance_m"] = std::isfinite(r.braking_min_clearance_m)
                               ? ordered_json(r.braking_min_clearance_m)
                               : ordered_json(nullptr);
    j["braking_check"] = b;
    const Percentiles pairs =
        percentiles(std::vector<double>(r.active_pairs.begin(), r.active_pairs.end()));
    j["active_pairs"] = {{"median", pairs.median}, {"max", pairs.max}};
  }
  j["warnings"] = r.warnings;
  j["status_counts"] = ordered_json::object();
  for (const auto& [k, v] : r.status_counts) j["status_counts"][k] = v;
  j["drones"] = ordered_json::array();
  for (const DroneSummary& d : r.drones) {
    ordered_json dj;
    dj["id"] = d.id;
    dj["max_abs_u"] = d.max_abs_u;
    dj["max_bound_violation"] = d.max_bound_violation;
    dj["min_obstacle_distance_m"] = opt(d.min_obstacle_distance_m);
    if (d.min_separation_m) {
      dj["min_separation_m"] = *d.min_separation_m;
      dj["nearest_drone"] = d.nearest_drone;
    }
    dj["arrived"] = d.arrived;
    dj["arrival_s"] = opt(d.arrival_s);
    dj["plan_unsafe_updates"] = d.plan_unsafe_updates;
    for (const DroneSummary::ProbeResult& p : d.probes) {
      if (p.count) {
        dj[p.key] = static_cast<long long>(std::llround(p.value));
      } else {
        dj[p.key] = p.value;
      }
    }
    dj["phases"] = ordered_json::array();
    for (const PhaseSummary& p : d.phases) {
      dj["phases"].push_back({{"t", p.t},
                              {"target", {p.target[0], p.target[1], p.target[2], p.target[3]}},
                              {"settle_s", opt(p.settle_s)},
                              {"overshoot_m", p.overshoot_m},
                              {"final_err_m", p.final_err_m}});
    }
    j["drones"].push_back(dj);
  }
  return j.dump(2) + "\n";
}

namespace {

void writeAtomically(const std::filesystem::path& path, const std::string& content) {
  const std::filesystem::path tmp = path.string() + ".partial";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw std::runtime_error(tmp.string() + ": cannot open for writing");
    out << content;
    out.close();
    if (!out) throw std::runtime_error(tmp.string() + ": write failed");
  }
  std::filesystem::rename(tmp, path);
}

}  // namespace

void writeRunOutputs(const RunResult& r, const std::string& dir) {
  std::filesystem::create_directories(dir);
  std::string csv =
      "t,drone,x,y,z,psi,vx,vy,u_f,u_s,u_z,u_psi,ref_x,ref_y,ref_z,ref_psi,solve_us,residual\n";
  char line[512];
  for (const TrajectoryRow& row : r.rows) {
    std::snprintf(line, sizeof line,
                  "%.3f,%d,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,"
                  "%.3f,%.6g\n",
                  row.t, row.drone, row.state[0], row.state[1], row.state[2], row.state[3],
                  row.state[4], row.state[5], row.u[0], row.u[1], row.u[2], row.u[3], row.ref[0],
                  row.ref[1], row.ref[2], row.ref[3], row.solve_us, row.residual);
    csv += line;
  }
  const std::filesystem::path d(dir);
  writeAtomically(d / "trajectory.csv", csv);
  if (!r.obstacle_rows.empty()) {
    std::string obs = "t,obstacle,x,y,z\n";
    for (const auto& [t, j, p] : r.obstacle_rows) {
      std::snprintf(line, sizeof line, "%.3f,%d,%.9g,%.9g,%.9g\n", t, j, p[0], p[1], p[2]);
      obs += line;
    }
    writeAtomically(d / "obstacles.csv", obs);
  }
  if (!r.min_separation_per_update.empty()) {
    std::string sep = "t,min_separation_m,active_pairs\n";
    for (std::size_t k = 0; k < r.min_separation_per_update.size(); ++k) {
      std::snprintf(line, sizeof line, "%.3f,%.9g,%d\n", k * r.dt, r.min_separation_per_update[k],
                    r.active_pairs[k]);
      sep += line;
    }
    writeAtomically(d / "separation.csv", sep);
  }
  writeAtomically(d / "summary.json", summaryJson(r));
}

}  // namespace fleetmpc
