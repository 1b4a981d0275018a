#pragma once
#include <array>
#include <cstddef>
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

/// A drone's prediction model by name (`drones[].model`): a DroneModelRegistry type and its
/// parameters (the loader fills in every default).
struct DroneModelSpec {
  std::string type = "velocity";  ///< a registered type (DroneModelRegistry::types())
  ModelParameters parameters;     ///< by name; absent ones take the type's defaults
  /// The model from the registry; throws std::invalid_argument on an unknown type or parameter.
  DroneModelPtr create() const;
  /// The velocity model's a_*, b_* among the parameters (defaults where absent): what the
  /// simulated plant flies when the scenario gives no plant.model.
  VelocityDroneParams velocity() const { return VelocityDroneModel::paramsFrom(parameters); }
};

/// One drone: its controller model, weights, bounds and targets.
struct DroneSpec {
  int id = 0;  ///< [0, 1e6]
  /// [m] (0, 5]: from the centre to the frame's farthest point (rotor tips, hull). Every
  /// keep-out is a centre distance: Scenario::validate refuses those the frames would touch
  /// within. Default: an AR.Drone 2.0 with its indoor hull (about 0.52 m across, Parrot's figure).
  double radius = 0.26;
  DroneModelSpec model;               ///< the controller's prediction model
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

/// Drone-drone avoidance of the fleet (docs/design.md).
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

/// The flight volume, scenario key `arena:` (README, scenario files). Without the key the arena is
/// the floor alone: min z = 0, the other five faces at the state limits' +-100 m / 100 m. With a
/// map, the layer that knows maps (src/) intersects it with the map's volume. Targets must lie
/// inside the box shrunk by the margin, and every drone's plan is kept there by a BoxWallCost.
struct ArenaSettings {
  Vec3 min = Vec3(-100.0, -100.0, 0.0);  ///< [m] finite, < max per axis; min z is the floor
  Vec3 max = Vec3(100.0, 100.0, 100.0);  ///< [m] finite
  /// [m] How far inside the walls targets must be and plans are kept, >= 0; below half the
  /// box's extent on every axis.
  double margin = 0.3;
  /// Weight w of the wall term (BoxWallCost), > 0. 300 (README, arena): on config/arena_walls.yaml
  /// the flights stay within 3.3 cm and the plans within 4.2 cm of the shrunk box (1000: 2.0 and
  /// 4.3 cm; 10000 diverges), and on config/arena_factory16.yaml the residual's maximum is that
  /// of the run without walls (1000: 50x larger spikes). A plan 0.2 m past the shrunk box meets a
  /// slope w (2 v - k) = 90, ten times the paper pair sigmoid's largest (b a d / 2 = 9).
  double wall_weight = 300.0;
  /// Who set each face, for messages ("arena", or "map volume" where a map's volume is tighter):
  /// index axis for the min faces, 3 + axis for the max faces.
  std::array<std::string, 6> face_owner{"arena", "arena", "arena", "arena", "arena", "arena"};
  Vec3 innerMin() const { return min + Vec3::Constant(margin); }
  Vec3 innerMax() const { return max - Vec3::Constant(margin); }
  /// Shrinks the box to its intersection with [lo, hi]; the faces that move are owned by `owner`.
  /// The result may be empty (min >= max): validate() reports it.
  void intersect(const Vec3& lo, const Vec3& hi, const std::string& owner);
};

/// The one point-in-arena check (the loader's validation and the service's targets and states):
/// true when p lies in the arena shrunk by `margin` (faces included; 0: the walls themselves).
/// Otherwise false, with the first face crossed described in `why` (no allocation), e.g.
/// "z = -0.5 below the arena floor 0.3 (arena.min z 0 + margin 0.3)",
/// "x = 99 beyond arena max x 3.2 (arena.max x 3.5 - margin 0.3)". A NaN coordinate is outside.
bool insideArena(const ArenaSettings& arena, const Vec3& p, double margin, char* why,
                 std::size_t why_size);

/// A closed-loop scenario: what `fleetmpc run` executes.
struct Scenario {
  std::string name;
  std::string source;     ///< file it was read from (for messages)
  double duration = 0.0;  ///< [s] (0, 86400]
  SolverSettings solver;  ///< solver.sampling_period is the control period dt
  std::vector<DroneSpec> drones;
  std::vector<ObstacleSpec> obstacles;
  PairAvoidanceSettings pair_avoidance;
  PlantSettings plant;
  FailsafeSettings failsafe;  ///< the drones' own hover and the braking-safe plan check
  ArenaSettings arena;
  /// Things that are allowed but probably not meant (drones starting inside each other's
  /// keep-out distance; targets held at the same time closer than holdingSpacing, at most
  /// kMaxSpacingWarnings pairs named): printed by the CLI and written to summary.json.
  std::vector<std::string> warnings;
  /// Throws ConfigError naming the field and value on inconsistent content (also an initial
  /// state or a target outside the arena shrunk by its margin, and an OCP whose solver
  /// workspace, estimatedSolverBytes, exceeds kMaxSolverBytes); refreshes warnings.
  void validate();
};

/// The spacing fleet targets need, in pair keep-out distances d, to be safe (docs/user-guide.md,
/// "Spacing rule"): at 2.5 d the pair sigmoid of the fleets (a = 3, b = 30) moves a parked drone
/// off its target by less than a millimetre.
constexpr double kFleetTargetSpacing = 2.5;
/// Pairs of close targets named one by one in Scenario::warnings; the rest are counted.
constexpr std::size_t kMaxSpacingWarnings = 5;

/// The closest two parked drones can be and still arrive: the distance r >= d beyond which one
/// neighbour's push, the slope 2 a b r sigma (1 - sigma) of the pair sigmoid (paper eq. (13)),
/// stays below the tracking cost's pull 2 q e at e = half the 10 cm arrival radius (q: the
/// drones' smallest position weight). The fleets' a = 3, b = 30, d = 1, q = 1: 1.928 m; measured:
/// targets 1.5 m apart, 0 of 6 arrive; 2.30 m (config/fleet_circle8.yaml), 8 of 8. Infinite
/// when q <= 0 (nothing pulls the drone to its target).
double holdingSpacing(const SigmoidParams& pair, double q);

/// The two largest frames (DroneSpec::radius) of a fleet: no pair keep-out or braking separation
/// may be below their sum. big: the drone with the largest radius (-1 without drones); second:
/// the largest of the others (-1 with one drone).
struct LargestFrames {
  int big = -1, second = -1;
  double reach = 0.0;  ///< their radii's sum (0 with fewer than two drones)
  /// "drones A and B (radius ra + rb = reach m)", for a load error.
  std::string describe(const std::vector<DroneSpec>& drones) const;
};
LargestFrames largestFrames(const std::vector<DroneSpec>& drones);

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
