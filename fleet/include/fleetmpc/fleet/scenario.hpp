#pragma once
#include <stdexcept>
#include <string>
#include <vector>

#include "fleetmpc/core/cmscgmres.hpp"
#include "fleetmpc/core/cost_terms.hpp"
#include "fleetmpc/core/velocity_drone_model.hpp"
#include "fleetmpc/fleet/braking.hpp"

namespace fleetmpc {

/// A reference state x* that becomes active at time t (paper Table I).
struct TargetChange {
  double t = 0.0;  ///< [s] [0, 86400]
  /// [x, y, z] [m] in [-1e4, 1e4], psi [rad] in [-1e3, 1e3], [vx, vy] [m/s] in [-100, 100]
  Vec6 state = Vec6::Zero();
};

/// One drone: its controller model, weights, bounds and targets.
struct DroneSpec {
  int id = 0;                         ///< [0, 1e6]
  VelocityDroneParams model;          ///< the controller's prediction model
  Vec6 initial_state = Vec6::Zero();  ///< the ranges of TargetChange::state
  /// Weights, each entry in [0, 1e6] (cost per unit^2): a larger ratio between two weights only
  /// makes the OCP stiffer, not the flight better.
  Vec6 q = (Vec6() << 1, 1, 1, 1, 0, 0).finished();   ///< paper eq. (8)
  Vec4 r = Vec4::Ones();                              ///< paper: garbled in print, kept in config
  Vec6 qf = (Vec6() << 1, 1, 1, 1, 0, 0).finished();  ///< terminal weight (paper: Q)
  /// paper eq. (6); each entry in [-100, 100] (command units), umin < 0 < umax
  Vec4 umin = -Vec4::Ones(), umax = Vec4::Ones();
  InputBoundSettings bounds;
  /// How the bounds enter the OCP: "saturation" (the model sees a smooth saturation of the input,
  /// SaturatedInputModel) or "dummy" (the paper's dummy inputs, eliminated: InputBoundCost).
  std::string bound_method = "dummy";
  double saturation_knee = 0.8;       ///< for "saturation": linear part of the box, in (0, 1)
  std::vector<TargetChange> targets;  ///< sorted by t, first at t = 0
  /// Target active at time t.
  const Vec6& targetAt(double t) const;
};

/// An obstacle carried as states (paper section IV-A): a point moving at constant velocity.
struct ObstacleSpec {
  Vec3 position = Vec3::Zero();  ///< [m] each in [-1e4, 1e4]
  Vec3 velocity = Vec3::Zero();  ///< [m/s] each in [-100, 100]
  SigmoidParams sigmoid;
};

/// Drone-drone avoidance of the fleet (DESIGN.md section 3, section 5).
struct PairAvoidanceSettings {
  SigmoidParams sigmoid;  ///< eq. (13); sigmoid.d is the pairwise keep-out distance d_des
  /// beta of PairRotationBiasCost (right-hand rule that resolves symmetric deadlocks), [0, 1e3];
  /// 0 disables it.
  double lateral_bias = 0.0;
  bool pruning = true;         ///< grid pruning of pairs that cannot interact (PairPruner)
  double pruning_slack = 0.5;  ///< [m] how far an update may move a plan, [0, 100]
  /// [m] Each update tracks a carrot at most this far from the drone, on the way to its target
  /// (0: the target itself, as the paper does). A far target pulls with 2 q |e|, which outgrows any
  /// bounded repulsion; the carrot bounds the pull so that the keep-out terms always win, and the
  /// drone cruises instead of charging into a crowd at full speed. [0, 1e3].
  double approach_distance = 0.0;
};

/// The simulated plant: the model with optional mismatch, lags and measurement noise.
struct PlantSettings {
  bool has_model = false;         ///< false: each drone flies its own controller model
  VelocityDroneParams model;      ///< true parameters when has_model
  double lag_z = 0.0;             ///< first-order lag [s] on the vertical rate, [0, 10]
  double lag_psi = 0.0;           ///< first-order lag [s] on the yaw rate, [0, 10]
  Vec6 noise_std = Vec6::Zero();  ///< std of the measured state's noise (m, rad, m/s), [0, 10]
  unsigned seed = 1;              ///< [0, 2^31 - 1]
  double step = 1e-3;             ///< RK4 integration step [s], [1e-5, 0.1], divides the period
};

/// A closed-loop scenario: what `fleetmpc run` executes.
struct Scenario {
  std::string name;
  std::string source;  ///< file it was read from (for messages)
  double duration = 0.0;  ///< [s] (0, 86400]
  SolverSettings solver;  ///< solver.sampling_period is the control period dt
  std::vector<DroneSpec> drones;
  std::vector<ObstacleSpec> obstacles;
  PairAvoidanceSettings pair_avoidance;
  PlantSettings plant;
  FailsafeSettings failsafe;  ///< the drones' own hover and the braking-safe plan check
  /// Things that are allowed but probably not meant (drones starting inside each other's
  /// keep-out distance): printed by the runner and written to summary.json.
  std::vector<std::string> warnings;
  /// Throws ConfigError naming the field and value on inconsistent content (also an OCP whose
  /// solver workspace, estimatedSolverBytes, exceeds kMaxSolverBytes); refreshes warnings.
  void validate();
};

/// Bad configuration: the message names the file, the key and the fault.
class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Reads a scenario YAML file. Unknown keys, keys given twice, missing required keys, wrong types,
/// out-of-range and non-finite values throw ConfigError("FILE: KEY: fault (value)"); a range
/// fault reads "FILE: KEY: must be in [lo, hi] UNIT, got 'VALUE' (line L)" (docs/config.md).
Scenario loadScenario(const std::string& path);
/// Same, from YAML text (`source` names it in messages).
Scenario parseScenario(const std::string& yaml_text, const std::string& source);

}  // namespace fleetmpc
