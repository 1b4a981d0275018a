#pragma once
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "fleetmpc/fleet/controller.hpp"
#include "fleetmpc/fleet/scenario.hpp"

namespace fleetmpc {

/// One row of trajectory.csv: one control update of one drone.
struct TrajectoryRow {
  double t;
  int drone;
  Vec6 state;  ///< true state at the update
  Vec4 u;      ///< command sent
  Vec4 ref;    ///< x*, y*, z*, psi*
  double solve_us;
  double residual;
};

/// Metrics of one target phase of one drone (summary.json "phases").
struct PhaseSummary {
  double t = 0.0;
  Vec4 target = Vec4::Zero();
  std::optional<double> settle_s;  ///< error stays < 5 cm from here to the phase end
  double overshoot_m = 0.0;        ///< largest excursion past the target along the step
  double final_err_m = 0.0;        ///< position error at the phase end
};

/// A per-drone quantity sampled at every plant instant (1 ms) and reduced over the run: the map
/// distance (minimum) or a count of positions inside occupied voxels (sum). Written to
/// summary.json per drone under `key`. Provided by the layer that knows what it measures.
struct PositionProbe {
  enum class Reduce { kMin, kSum };
  std::string key;
  std::function<double(const Vec3&)> sample;
  Reduce reduce = Reduce::kMin;
};

struct DroneSummary {
  int id = 0;
  double max_abs_u = 0.0;            ///< of the commands sent
  double max_bound_violation = 0.0;  ///< how far the solver's first input left its bounds
  std::optional<double> min_obstacle_distance_m;  ///< over the 1 ms plant instants
  /// Fleets: the closest approach to any other drone over the 1 ms plant instants, and its id.
  std::optional<double> min_separation_m;
  int nearest_drone = -1;
  bool arrived = false;  ///< within kArrivalRadius of its final target at the end
  /// Start of the final stretch within kArrivalRadius of the final target (null: not arrived).
  std::optional<double> arrival_s;
  /// One reduced value per PositionProbe of the run, in order.
  struct ProbeResult {
    std::string key;
    double value = 0.0;
    bool count = false;  ///< a sum of indicator samples: written as an integer
  };
  std::vector<ProbeResult> probes;
  std::vector<PhaseSummary> phases;
  /// Updates whose plan the run's plan check (RunOptions::plan_check) found unsafe: the drone
  /// braked to hover instead of flying the plan.
  int plan_unsafe_updates = 0;
};

/// A drone has arrived when it ends within this distance of its final target [m].
constexpr double kArrivalRadius = 0.10;

/// The closest approach of two drones (ids) over the run.
struct ClosestPair {
  int drone_a = -1, drone_b = -1;
  double t = 0.0;
  double distance_m = 0.0;
};

struct Percentiles {
  double median = 0.0, p95 = 0.0, p99 = 0.0, max = 0.0;
};
Percentiles percentiles(std::vector<double> values);

struct RunResult {
  std::string scenario;
  double dt = 0.0;
  int updates = 0;
  double init_us = 0.0;  ///< the initial Newton solve at t = 0
  double init_residual = 0.0;
  std::vector<double> solve_us;       ///< per update
  std::vector<double> residual;       ///< per update
  std::vector<int> gmres_iterations;  ///< per update (continuation step and correctors)
  /// Solver mode ("continuation" or "converged") and, converged, its time budget [s].
  std::string solver_mode = "continuation";
  double time_budget_s = 0.0;
  std::vector<int> newton_iterations;  ///< per update (converged mode's, after the continuation)
  std::map<std::string, int> status_counts;
  std::vector<double> obstacle_keep_out_m;  ///< d of each obstacle's sigmoid
  std::vector<std::string> warnings;        ///< the scenario's (Scenario::warnings)
  /// Fleets (two drones or more): pairwise keep-out d_des and the closest approach over every
  /// 1 ms plant instant.
  std::optional<double> keep_out_m;
  std::optional<ClosestPair> closest_pair;
  /// Per update: the smallest pair distance over the update's plant instants (fleets only).
  std::vector<double> min_separation_per_update;
  std::vector<int> active_pairs;  ///< per update, after pruning
  /// Braking-safe plans (fleets, failsafe.braking_check): commands replaced by the drone's own
  /// hover, updates with at least one, and the smallest clearance of the braking paths after the
  /// check (+inf: no drones in reach of each other).
  int braking_commands = 0, updates_with_braking = 0;
  double braking_min_clearance_m = 0.0;
  std::vector<DroneSummary> drones;
  std::vector<TrajectoryRow> rows;
  /// Obstacle positions per update: (t, obstacle, position).
  std::vector<std::tuple<double, int, Vec3>> obstacle_rows;
};

struct RunOptions {
  /// Called about every `progress_every` simulated seconds with (t, duration); empty: silent.
  std::function<void(double, double)> progress;
  double progress_every = 5.0;
  /// Run this many updates instead of duration / dt (benchmarks); 0: use the duration.
  int updates = 0;
  /// Extra stage-cost terms per drone (map costs), see FleetController.
  std::vector<DroneCostFactory> drone_costs;
  std::vector<PositionProbe> probes;
  /// The point each drone tracks at time t instead of its scenario target (the map layer's
  /// carrot along a global path); empty: the target. (drone index, t, measured state, target).
  std::function<Vec6(int, double, const Vec6&, const Vec6&)> track;
  /// Checks the plan of every drone after each update, before its command is sent: sets
  /// unsafe[i] for a drone that must brake to hover instead (the map layer: a predicted point
  /// inside the keep-out, or an update that is not ok). Empty: no check.
  std::function<void(double t, const FleetController&, const ControlOutput&,
                     std::vector<char>* unsafe)>
      plan_check;
  /// Called before update k (fault injection in tests: a poisoned warm start). Empty: nothing.
  std::function<void(int k, FleetController&)> before_update;
};

/// Runs the scenario in closed loop on the embedded simulator (plant integrated with RK4 at
/// plant.step between control updates). Deterministic for a given scenario (seeded noise).
RunResult runScenario(const Scenario& scenario, const RunOptions& options = {});

/// summary.json content.
std::string summaryJson(const RunResult& r);
/// Writes trajectory.csv, summary.json (and obstacles.csv with obstacles) into dir. Files are
/// written to temporaries and renamed, so an interrupted run leaves no half-written file.
void writeRunOutputs(const RunResult& r, const std::string& dir);

}  // namespace fleetmpc
