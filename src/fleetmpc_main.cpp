// fleetmpc: command-line front end. This file: run (closed loop on the embedded simulator) and
// bench (the solver update alone, timed).
#include <spawn.h>
#include <sys/wait.h>
#include <CLI/CLI.hpp>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>

#include "commands.hpp"
#include "fleetmpc/core/batch_math.hpp"
#include "fleetmpc/fleet/arena.hpp"
#include "fleetmpc/fleet/runner.hpp"
#include "fleetmpc/fleet/scenario.hpp"
#include "fleetmpc/version.hpp"
#include "map_scenario.hpp"
#include "run_output_dir.hpp"

extern char** environ;

#ifndef FLEETMPC_CONFIG_DIR
#define FLEETMPC_CONFIG_DIR "config"
#endif
#ifndef FLEETMPC_PLOT_SCRIPT
#define FLEETMPC_PLOT_SCRIPT ""
#endif

namespace {

using namespace fleetmpc;

/// <prefix>/share/fleetmpc of an installed fleetmpc (bin/fleetmpc -> ../share/fleetmpc), found from
/// the executable's own path; empty in the build tree, where the source tree's files are used.
std::filesystem::path installedShareDir() {
#ifdef FLEETMPC_SHARE_SUBDIR
  std::error_code ec;
  const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    const std::filesystem::path share = exe.parent_path().parent_path() / FLEETMPC_SHARE_SUBDIR;
    if (std::filesystem::is_directory(share / "config", ec)) return share;
  }
#endif
  return {};
}

/// The bundled scenarios: share/fleetmpc/config when installed, else the source tree's config/.
std::string configDir() {
  const std::filesystem::path share = installedShareDir();
  return share.empty() ? std::string(FLEETMPC_CONFIG_DIR) : (share / "config").string();
}

/// tools/plot_run.py: share/fleetmpc/plot_run.py when installed, else the source tree's.
std::string plotScript() {
  const std::filesystem::path share = installedShareDir();
  return share.empty() ? std::string(FLEETMPC_PLOT_SCRIPT) : (share / "plot_run.py").string();
}

/// The per-drone table, one line per drone for any fleet size: arrival, the final target's error,
/// the phases settled within 5 cm and the worst overshoot, the closest approach to another drone
/// (fleets), to an obstacle and to the map (when the run has them), the largest command and how far
/// the solver's first input left its bounds. Columns a run does not have are left out.
void printDroneTable(const RunResult& r) {
  const bool fleet = r.drones.size() > 1;
  bool obstacles = false;
  std::vector<std::string> probe_keys;
  for (const DroneSummary& d : r.drones) {
    obstacles = obstacles || d.min_obstacle_distance_m.has_value();
    for (const DroneSummary::ProbeResult& p : d.probes) {
      if (std::find(probe_keys.begin(), probe_keys.end(), p.key) == probe_keys.end())
        probe_keys.push_back(p.key);
    }
  }
  const bool map_dist =
      std::find(probe_keys.begin(), probe_keys.end(), "min_map_distance_m") != probe_keys.end();
  const bool inside =
      std::find(probe_keys.begin(), probe_keys.end(), "inside_occupied") != probe_keys.end();
  std::printf("\n  %5s %7s %7s %9s %7s %9s", "drone", "arrived", "at [s]", "final err", "settled",
              "overshoot");
  if (fleet) std::printf(" %-16s", "min sep (to)");
  if (obstacles) std::printf(" %9s", "min obst");
  if (map_dist) std::printf(" %9s", "min map");
  if (inside) std::printf(" %7s", "inside");
  std::printf(" %6s %10s\n", "max|u|", "bound viol");
  for (const DroneSummary& d : r.drones) {
    int settled = 0;
    double overshoot = 0.0;
    for (const PhaseSummary& p : d.phases) {
      settled += p.settle_s.has_value();
      overshoot = std::max(overshoot, p.overshoot_m);
    }
    char at[16] = "-", settle[16], sep[32] = "";
    if (d.arrival_s) std::snprintf(at, sizeof at, "%.2f", *d.arrival_s);
    std::snprintf(settle, sizeof settle, "%d/%zu", settled, d.phases.size());
    std::printf("  %5d %7s %7s %7.3f m %7s %7.3f m", d.id, d.arrived ? "yes" : "NO", at,
                d.phases.empty() ? 0.0 : d.phases.back().final_err_m, settle, overshoot);
    if (fleet) {
      if (d.min_separation_m) {
        std::snprintf(sep, sizeof sep, "%6.3f m (%d)", *d.min_separation_m, d.nearest_drone);
      }
      std::printf(" %-16s", sep);
    }
    if (obstacles) {
      if (d.min_obstacle_distance_m) {
        std::printf(" %7.3f m", *d.min_obstacle_distance_m);
      } else {
        std::printf(" %9s", "-");
      }
    }
    // The map's probes (map_scenario.cpp): a distance [m], and a count of 1 ms instants.
    const std::pair<const char*, bool> probe_columns[] = {{"min_map_distance_m", map_dist},
                                                          {"inside_occupied", inside}};
    for (const auto& [key, shown] : probe_columns) {
      if (!shown) continue;
      const std::string k = key;
      const auto it = std::find_if(d.probes.begin(), d.probes.end(),
                                   [&](const DroneSummary::ProbeResult& p) { return p.key == k; });
      const bool count = k == "inside_occupied";
      if (it == d.probes.end()) {
        std::printf(count ? " %7s" : " %9s", "-");
      } else if (it->count) {
        std::printf(" %7lld", static_cast<long long>(std::llround(it->value)));
      } else {
        std::printf(" %7.3f m", it->value);
      }
    }
    std::printf(" %6.3f %10.2e\n", d.max_abs_u, d.max_bound_violation);
  }
}

/// Each target phase of each drone (time, target, settling into 5 cm, overshoot, final error).
void printPhases(const DroneSummary& d) {
  std::printf("  drone %d phases:\n    %7s  %-28s %9s %10s %10s\n", d.id, "t [s]",
              "target (x, y, z, psi)", "settle [s]", "overshoot", "final err");
  for (const PhaseSummary& p : d.phases) {
    char target[64], settle[16];
    std::snprintf(target, sizeof target, "(%.2f, %.2f, %.2f, %.2f)", p.target[0], p.target[1],
                  p.target[2], p.target[3]);
    if (p.settle_s) {
      std::snprintf(settle, sizeof settle, "%.2f", *p.settle_s);
    } else {
      std::snprintf(settle, sizeof settle, "never");
    }
    std::printf("    %7.2f  %-28s %9s %8.3f m %8.3f m\n", p.t, target, settle, p.overshoot_m,
                p.final_err_m);
  }
}

/// Fleets up to this size also get each drone's phase table; larger ones the per-drone line only
/// (summary.json has every phase of every drone).
constexpr std::size_t kMaxDronesWithPhaseTables = 4;

void printTable(const RunResult& r) {
  const Percentiles t = percentiles(r.solve_us), res = percentiles(r.residual);
  std::printf("\nscenario %s: %d updates at dt = %.3g s\n", r.scenario.c_str(), r.updates, r.dt);
  std::printf("  solve time [us]   median %8.1f   p99 %8.1f   max %8.1f   (initial Newton %.0f)\n",
              t.median, t.p99, t.max, r.init_us);
  std::printf("  residual ||F||    median %8.2e   p95 %8.2e   max %8.2e\n", res.median, res.p95,
              res.max);
  if (r.solver_mode == "converged") {
    const Percentiles its =
        percentiles(std::vector<double>(r.newton_iterations.begin(), r.newton_iterations.end()));
    std::printf(
        "  newton iterations median %6.0f   p95 %8.0f   max %8.0f   (converged, budget %.3g ms)\n",
        its.median, its.p95, its.max, 1e3 * r.time_budget_s);
  }
  std::printf("  status           ");
  for (const auto& [k, v] : r.status_counts) std::printf(" %s: %d", k.c_str(), v);
  std::printf("\n");
  for (const std::string& w : r.warnings) std::printf("  warning: %s\n", w.c_str());
  if (r.keep_out_m) {
    int arrived = 0;
    double last = 0.0;
    for (const DroneSummary& d : r.drones) {
      arrived += d.arrived;
      if (d.arrival_s) last = std::max(last, *d.arrival_s);
    }
    std::printf(
        "  fleet: %zu drones, %d arrived (last at %.1f s); min separation %.3f m (keep-out "
        "%.2f m), drones %d and %d at t = %.2f s\n",
        r.drones.size(), arrived, last, r.closest_pair->distance_m, *r.keep_out_m,
        r.closest_pair->drone_a, r.closest_pair->drone_b, r.closest_pair->t);
  }
  printDroneTable(r);
  if (r.drones.size() <= kMaxDronesWithPhaseTables) {
    for (const DroneSummary& d : r.drones) printPhases(d);
  } else {
    std::printf("  (each drone's target phases: summary.json, drones[].phases)\n");
  }
}

/// Runs argv (argv[0] looked up on PATH when it has no '/') without a shell and waits for it.
/// Returns its exit status; -1 when it could not be started (*spawn_errno set), 128 + the signal
/// when a signal ended it.
int runProgram(const std::vector<std::string>& args, int* spawn_errno) {
  std::vector<char*> argv;
  for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  pid_t pid = 0;
  const int rc = posix_spawnp(&pid, argv[0], nullptr, nullptr, argv.data(), environ);
  if (rc != 0) {
    *spawn_errno = rc;
    return -1;
  }
  int status = 0;
  while (waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) {
      *spawn_errno = errno;
      return -1;
    }
  }
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

/// tools/plot_run.py's exit status when its interpreter has no matplotlib.
constexpr int kPlotNoMatplotlib = 3;

/// Draws the plots of `dir` with tools/plot_run.py. Every failure is a warning on stderr naming
/// what is missing (the script, python3, matplotlib) or the script's exit status; returns false.
bool runPlots(const std::string& dir) {
  const std::string script = plotScript();
  if (script.empty() || !std::filesystem::exists(script)) {
    std::fprintf(stderr, "fleetmpc: warning: plots skipped: the plot script %s is missing\n",
                 script.empty() ? "tools/plot_run.py" : script.c_str());
    return false;
  }
  // matplotlib comes from Debian's python3-matplotlib: the system interpreter first (a PATH one,
  // e.g. a virtualenv's, may lack it); FLEETMPC_PYTHON names another.
  const char* env = std::getenv("FLEETMPC_PYTHON");
  const std::string python = env && *env                                   ? env
                             : std::filesystem::exists("/usr/bin/python3") ? "/usr/bin/python3"
                                                                           : "python3";
  int err = 0;
  std::fflush(stdout);  // the table before the script's own lines
  const int rc = runProgram({python, script, dir}, &err);
  if (rc == 0) return true;
  if (rc < 0) {
    std::fprintf(stderr,
                 "fleetmpc: warning: plots skipped: cannot run the Python interpreter '%s' (%s); "
                 "install python3 and python3-matplotlib, or set FLEETMPC_PYTHON\n",
                 python.c_str(), std::strerror(err));
  } else if (rc == kPlotNoMatplotlib) {
    std::fprintf(stderr,
                 "fleetmpc: warning: plots skipped: matplotlib is missing for '%s' (Debian: "
                 "apt-get install python3-matplotlib)\n",
                 python.c_str());
  } else {
    std::fprintf(stderr, "fleetmpc: warning: plots skipped: %s %s failed with exit status %d\n",
                 python.c_str(), script.c_str(), rc);
  }
  return false;
}

/// `run`'s exit status when the run itself went through but a drone did not arrive.
constexpr int kExitNotArrived = 3;

}  // namespace

namespace fleetmpc {

void addRunCommands(CLI::App& app, int& exit_code) {
  struct RunArgs {
    std::string scenario, out;
    bool no_plots = false, quiet = false, force = false, allow_fail = false;
    int kmax = 0;  ///< 0: the scenario's
  };
  auto run_args = std::make_shared<RunArgs>();
  CLI::App* run =
      app.add_subcommand("run", "run a scenario in closed loop on the embedded simulator");
  run->add_option("scenario", run_args->scenario, "scenario YAML file")->required();
  run->add_option("--out", run_args->out,
                  "output folder (trajectory.csv, summary.json, plots): new or empty, or --force")
      ->required();
  run->add_flag(
      "--force", run_args->force,
      "use a non-empty --out folder: replace the files a run writes there, keep the rest");
  run->add_flag("--no-plots", run_args->no_plots, "do not write PNG plots");
  run->add_flag("--quiet", run_args->quiet, "no progress output");
  run->add_flag("--allow-fail", run_args->allow_fail,
                "exit 0 even when a drone entered an occupied voxel or did not arrive (map runs)");
  run->add_option("--kmax", run_args->kmax,
                  "override solver.kmax, the GMRES iterations per update at most (the paper: 10)")
      ->check(CLI::Range(1, 1000));
  run->callback([run_args, &exit_code] {
    const RunArgs& a = *run_args;
    Scenario sc = loadScenario(a.scenario);  // before anything is written
    if (a.kmax > 0) sc.solver.kmax = a.kmax;
    RunOptions opt;
    std::optional<ScenarioMap> map = loadScenarioMap(a.scenario);
    std::shared_ptr<PlanningLog> planning;
    if (map) {
      restrictArenaToMap(*map, &sc);
      buildPlanner(&*map, sc);
      checkScenarioPoints(*map, sc);  // exit 2 before any output
      addMapToRun(*map, &opt);
      planning = addPlanningToRun(*map, sc, &opt);
      if (!a.quiet) {
        std::fprintf(stderr,
                     "[fleetmpc] map %s: %.3g m voxels, distance field %zu nodes (%.1f MB) in "
                     "%.2f s, keep-out %.2f m\n",
                     map->source.c_str(), map->map->resolution(), map->field->nodeCount(),
                     map->field->memoryBytes() / 1e6, map->field->buildSeconds(), map->sigmoid.d);
      }
    }
    if (!a.quiet) {
      opt.progress = [](double t, double total) {
        std::fprintf(stderr, "\r[fleetmpc] simulated %5.1f / %.1f s", t, total);
        if (t >= total - 1e-9) std::fprintf(stderr, "\n");
      };
      opt.progress_every = 1.0;
    }
    // After the scenario loaded, before anything is simulated: a refused folder costs no run.
    prepareOutputDir(a.out, a.force, "run");
    for (const std::string& w : sc.warnings)
      std::fprintf(stderr, "fleetmpc: warning: %s\n", w.c_str());
    const RunResult r = runScenario(sc, opt);
    writeRunOutputs(r, a.out);
    if (map) writeMapSlice(*map, r, a.out);
    printTable(r);
    const int map_code = map ? reportMapRun(*map, sc, r, planning.get(), false) : 0;
    std::printf("\nwrote %s/trajectory.csv and %s/summary.json\n", a.out.c_str(), a.out.c_str());
    if (!a.no_plots && runPlots(a.out)) std::printf("wrote plots to %s/*.png\n", a.out.c_str());
    // A run whose drones do not reach their final targets failed its purpose, whatever the
    // solver's status: exit non-zero (the outputs are written for the post-mortem).
    std::string missing;
    int not_arrived = 0;
    for (const DroneSummary& d : r.drones) {
      if (d.arrived) continue;
      missing += (not_arrived++ ? ", " : "") + std::to_string(d.id);
    }
    exit_code = 0;
    if (not_arrived > 0) {
      std::fprintf(
          stderr,
          "fleetmpc: %d of %zu drones did not arrive (within %.2f m of the final target at "
          "the end): %s; exit status %d\n",
          not_arrived, r.drones.size(), kArrivalRadius, missing.c_str(), kExitNotArrived);
      exit_code = kExitNotArrived;
    }
    // With a map, also a drone that entered an occupied voxel (reportMapRun lists them).
    if (map_code != 0) exit_code = kExitNotArrived;
    if (a.allow_fail && exit_code != 0) {
      std::fprintf(stderr, "fleetmpc: --allow-fail: exit status 0 instead of %d\n", exit_code);
      exit_code = 0;
    }
  });

  struct BenchArgs {
    std::string scenario;
    int updates = 0;
    std::vector<int> drones;
    bool json = false, no_map = false, no_bias = false;
    double gmres_tolerance = -1.0;  ///< < 0: the scenario's
    std::vector<int> kmax;          ///< empty: the scenario's; several: one run each
    std::vector<int> threads;       ///< empty: the scenario's solver.threads; several: one run each
    std::string mode;               ///< empty: the scenario's solver.mode
  };
  auto bench_args = std::make_shared<BenchArgs>();
  CLI::App* bench = app.add_subcommand(
      "bench",
      "time the solver update alone on a scenario's closed loop, or on circles of M drones");
  bench->add_option("scenario", bench_args->scenario,
                    "scenario YAML file (with --drones: the base of the circles; default "
                    "config/arena_circle8.yaml)");
  bench
      ->add_option("--updates", bench_args->updates,
                   "number of updates to time (0: the scenario's length; with --drones: 100)")
      ->check(CLI::Range(0, 10000000));
  bench
      ->add_option("--drones", bench_args->drones,
                   "comma-separated fleet sizes: antipodal circles, each with pruning on and off")
      ->delimiter(',')
      ->check(CLI::Range(1, 10000));
  bench->add_flag("--json", bench_args->json, "print JSON");
  bench
      ->add_option("--gmres-tolerance", bench_args->gmres_tolerance,
                   "override solver.gmres_tolerance (0: always kmax GMRES iterations, as in the "
                   "paper)")
      ->check(CLI::Range(0.0, 0.999999));
  bench
      ->add_option("--kmax", bench_args->kmax,
                   "override solver.kmax, the GMRES iterations per update at most (the paper: "
                   "10); comma-separated: one run per value (e.g. 6,10, the fleets' and the "
                   "paper's)")
      ->delimiter(',')
      ->check(CLI::Range(1, 1000));
  bench
      ->add_option("--mode", bench_args->mode,
                   "override solver.mode: continuation (the paper's) or converged (Newton within "
                   "solver.time_budget)")
      ->check(CLI::IsMember({"continuation", "converged"}));
  bench
      ->add_option("--threads", bench_args->threads,
                   "override solver.threads; comma-separated: one run per value, each timed "
                   "against the first (speed-up = its median / the first's)")
      ->delimiter(',')
      ->check(CLI::Range(1, 64));
  bench->add_flag("--no-map", bench_args->no_map,
                  "leave out the scenario's map term (to measure what the map costs)");
  bench->add_flag("--no-bias", bench_args->no_bias,
                  "leave out the pairs' lateral bias (pair_avoidance.lateral_bias = 0): M drones "
                  "and one sigmoid per pair, the stacked problem of other C/GMRES codes");
  bench->callback([bench_args, &exit_code] {
    const BenchArgs& a = *bench_args;
    // The kmax values to run: the scenario's (0) when none is given.
    const std::vector<int> kmaxes = a.kmax.empty() ? std::vector<int>{0} : a.kmax;
    // The thread counts (the scenario's, 0, when none is given).
    const std::vector<int> threads = a.threads.empty() ? std::vector<int>{0} : a.threads;
    if (a.drones.empty()) {
      if (a.scenario.empty()) throw InputError("bench: give a SCENARIO or --drones");
      const Scenario loaded = loadScenario(a.scenario);
      for (const int kmax : kmaxes) {
        double first_median = 0.0;
        for (std::size_t ti = 0; ti < threads.size(); ++ti) {
          Scenario sc = loaded;
          if (threads[ti] > 0) sc.solver.threads = threads[ti];
          if (a.no_bias) sc.pair_avoidance.lateral_bias = 0.0;
          RunOptions opt;
          opt.updates = a.updates;
          if (!a.no_map) {
            if (const auto map = loadScenarioMap(a.scenario)) {
              restrictArenaToMap(*map, &sc);
              addMapToRun(*map, &opt);
            }
          }
          if (a.gmres_tolerance >= 0.0) sc.solver.gmres_tolerance = a.gmres_tolerance;
          if (kmax > 0) sc.solver.kmax = kmax;
          if (!a.mode.empty()) {
            sc.solver.mode =
                a.mode == "converged" ? SolverMode::kConverged : SolverMode::kContinuation;
          }
          const RunResult r = runScenario(sc, opt);
          const Percentiles t = percentiles(r.solve_us);
          const Percentiles it = percentiles(
              std::vector<double>(r.gmres_iterations.begin(), r.gmres_iterations.end()));
          if (a.json) {
            nlohmann::ordered_json j;
            j["scenario"] = sc.name;
            j["map"] = !opt.drone_costs.empty();
            j["gmres_tolerance"] = sc.solver.gmres_tolerance;
            j["kmax"] = sc.solver.kmax;
            j["mode"] = toString(sc.solver.mode);
            j["updates"] = r.updates;
            j["solve_us"] = {{"median", t.median}, {"p99", t.p99}, {"max", t.max}};
            j["gmres_iterations"] = {{"median", it.median}, {"max", it.max}};
            j["threads"] = sc.solver.threads;
            if (ti > 0) j["speedup"] = first_median / t.median;
            std::cout << j.dump() << std::endl;
          } else {
            std::printf(
                "%s: %d updates, threads %d, solve_us median %.2f p99 %.2f max %.2f, GMRES "
                "iterations median %.0f max %.0f",
                sc.name.c_str(), r.updates, sc.solver.threads, t.median, t.p99, t.max, it.median,
                it.max);
            if (ti > 0)
              std::printf(", median %.3fx of threads %d", t.median / first_median,
                          threads[0] > 0 ? threads[0] : loaded.solver.threads);
            std::printf("\n");
          }
          if (ti == 0) first_median = t.median;
        }
      }
      exit_code = 0;
      return;
    }
    const std::string base_path =
        a.scenario.empty() ? configDir() + "/arena_circle8.yaml" : a.scenario;
    const Scenario base = loadScenario(base_path);
    RunOptions opt;
    opt.updates = a.updates > 0 ? a.updates : 100;
    nlohmann::ordered_json runs = nlohmann::ordered_json::array();
    if (!a.json) {
      std::printf(
          "circles from %s, %d updates each\n%6s %8s %5s %7s %12s %12s %12s %12s %10s %9s\n",
          base_path.c_str(), opt.updates, "drones", "pruning", "kmax", "threads", "median [us]",
          "p99 [us]", "max [us]", "residual", "pairs", "x first");
    }
    for (int m : a.drones) {
      for (bool pruning : {true, false}) {
        for (const int kmax : kmaxes) {
          double first_median = 0.0;
          for (std::size_t ti = 0; ti < threads.size(); ++ti) {
            if (m == 1 && !pruning) continue;  // no pairs to prune
            Scenario sc = circleScenario(m, base);
            if (threads[ti] > 0) sc.solver.threads = threads[ti];
            sc.pair_avoidance.pruning = pruning;
            if (a.gmres_tolerance >= 0.0) sc.solver.gmres_tolerance = a.gmres_tolerance;
            if (kmax > 0) sc.solver.kmax = kmax;
            if (!a.mode.empty()) {
              sc.solver.mode =
                  a.mode == "converged" ? SolverMode::kConverged : SolverMode::kContinuation;
            }
            if (a.no_bias) sc.pair_avoidance.lateral_bias = 0.0;
            std::fprintf(stderr,
                         "[fleetmpc] bench: %d drones, pruning %s, kmax %d, threads %d ...\n", m,
                         pruning ? "on" : "off", sc.solver.kmax, sc.solver.threads);
            const RunResult r = runScenario(sc, opt);
            const Percentiles t = percentiles(r.solve_us), res = percentiles(r.residual);
            const Percentiles pairs =
                percentiles(std::vector<double>(r.active_pairs.begin(), r.active_pairs.end()));
            nlohmann::ordered_json run;
            run["drones"] = m;
            run["pruning"] = pruning;
            run["lateral_bias"] = sc.pair_avoidance.lateral_bias;
            run["updates"] = r.updates;
            run["solve_us"] = {{"median", t.median}, {"p99", t.p99}, {"max", t.max}};
            run["residual_median"] = res.median;
            run["gmres_tolerance"] = sc.solver.gmres_tolerance;
            run["kmax"] = sc.solver.kmax;
            run["gmres_iterations_median"] =
                percentiles(
                    std::vector<double>(r.gmres_iterations.begin(), r.gmres_iterations.end()))
                    .median;
            run["active_pairs_median"] = pairs.median;
            run["threads"] = sc.solver.threads;
            if (ti > 0) run["speedup"] = first_median / t.median;
            runs.push_back(run);
            if (!a.json) {
              std::printf("%6d %8s %5d %7d %12.1f %12.1f %12.1f %12.2e %10.0f", m,
                          pruning ? "on" : "off", sc.solver.kmax, sc.solver.threads, t.median,
                          t.p99, t.max, res.median, pairs.median);
              if (ti > 0) std::printf(" %9.3f", t.median / first_median);
              std::printf("\n");
            }
            if (ti == 0) first_median = t.median;
          }
        }
      }
    }
    if (a.json) {
      nlohmann::ordered_json j;
      j["vector_math"] = batchMathIsVectorised();  // batched exp and trig (libmvec)
      j["runs"] = runs;
      std::cout << j.dump() << std::endl;
    }
    exit_code = 0;
  });
}

}  // namespace fleetmpc

int main(int argc, char** argv) {
  using namespace fleetmpc;
  CLI::App app{
      "fleetmpc: centralised nonlinear MPC (CMSCGMRES) for fleets of velocity-command drones"};
  app.require_subcommand(1);
  const std::string march = FLEETMPC_BUILD_MARCH;
  app.set_version_flag("--version",
                       std::string("fleetmpc ") + FLEETMPC_VERSION_STRING + "\ninstruction set: " +
                           (march == "default" ? "the compiler's default" : "-march=" + march) +
                           (batchMathIsVectorised() ? " (libmvec vector math)" : ""));
  // Each subcommand runs in its CLI11 callback and leaves its exit code here; errors are thrown
  // and mapped to exit codes below (2: bad configuration or input, 1: anything else).
  int exit_code = 0;
  addRunCommands(app, exit_code);
  addMapCommands(app, exit_code);
#ifdef FLEETMPC_HAVE_DDS
  addServiceCommands(app, exit_code);
  addBridgeCommands(app, exit_code);
#endif
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // CLI11's own codes (105 for a bad value, 106 for a missing one, ...) would tell scripts
    // nothing: every usage error exits 2, --help and --version 0.
    return app.exit(e) == 0 ? 0 : 2;
  } catch (const ConfigError& e) {
    std::fprintf(stderr, "fleetmpc: configuration error: %s\n", e.what());
    return 2;
  } catch (const MapError& e) {
    std::fprintf(stderr, "fleetmpc: map error: %s\n", e.what());
    return 2;
  } catch (const InputError& e) {
    std::fprintf(stderr, "fleetmpc: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fleetmpc: error: %s\n", e.what());
    return 1;
  }
  return exit_code;
}
