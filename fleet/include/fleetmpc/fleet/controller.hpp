#pragma once
#include <functional>
#include <memory>
#include <optional>
#include <vector>

#include "fleetmpc/core/cmscgmres.hpp"
#include "fleetmpc/core/saturated_input_model.hpp"
#include "fleetmpc/fleet/pair_costs.hpp"
#include "fleetmpc/fleet/scenario.hpp"

namespace fleetmpc {

/// Builds an extra per-drone stage cost for all drones of the problem from the offsets of their
/// blocks in the stacked state: one term per drone, or one term that sums the cost over them (the
/// map term, which then evaluates the drones of a stage together). The fleet knows nothing of maps:
/// the layer that does (src/, with mapping/) passes a factory per extra cost, applied at every
/// build, so also to drones that join later.
using DroneCostFactory =
    std::function<std::vector<CostTermPtr>(const std::vector<int>& drone_x_offsets)>;
/// A DroneCostFactory of one term per drone from a builder of one drone's term.
DroneCostFactory eachDrone(std::function<CostTermPtr(int x_offset)> make);

/// What the controller did in one update.
struct ControlOutput {
  SolveInfo info;
  std::vector<Vec4> commands;    ///< per drone, always within its bounds (hover on failure)
  std::vector<Vec4> raw_inputs;  ///< the solver's first inputs before clamping
  bool hover_failsafe = false;   ///< the solve failed: hover commanded, warm start reset
  int active_pairs = 0;          ///< drone pairs evaluated in this update (after pruning)
};

/// The centralised NMPC controller: one OCP over all drones (blocks of the stacked state) and the
/// obstacles carried as states, solved by one CmscgmresSolver (one GMRES over all drones). With
/// one drone and no obstacles it is the paper's position controller.
///
/// Drones are addressed by index 0..droneCount()-1 in the order they were added; addDrone and
/// removeDrone change the sizes between updates (allocating then, and only then) and keep the
/// other drones' warm start.
class FleetController {
 public:
  /// arena: when set, every drone gets a BoxWallCost keeping its plan inside the arena shrunk by
  /// the margin (runs and the service pass the scenario's, which always has at least the floor).
  FleetController(const std::vector<DroneSpec>& drones, const std::vector<ObstacleSpec>& obstacles,
                  const PairAvoidanceSettings& pairs, const SolverSettings& settings,
                  std::vector<DroneCostFactory> drone_costs = {},
                  std::optional<ArenaSettings> arena = std::nullopt);

  int droneCount() const { return static_cast<int>(specs_.size()); }
  const DroneSpec& drone(int index) const { return specs_.at(index); }
  /// Index of the drone with this id, or -1.
  int indexOf(int id) const;
  /// Appends a drone (its targets' first entry is its initial target). Throws std::invalid_argument
  /// on a duplicate id.
  void addDrone(const DroneSpec& spec);
  /// Removes the drone with this id (throws std::invalid_argument if there is none). The fleet may
  /// become empty: update() then commands nothing.
  void removeDrone(int id);

  void setTarget(int drone, const Vec6& target);
  /// The commands the drones fly since the last update, where the caller changed them (braking,
  /// a hover): the models' observers (DroneModel::estimate) integrate them at the next update.
  /// Without a call, the last update's commands (their own hover after a failure). One per drone.
  void setAppliedCommands(const std::vector<Vec4>& commands);
  /// Drone i's prediction model (the registry's, DroneSpec::model).
  const DroneModel& droneModel(int i) const { return *drone_models_.at(i); }
  /// One control update at time t. drone_states: measured state per drone index;
  /// obstacle_states: [position, velocity] per obstacle. The first call (and any call after a
  /// failure or a resize) initialises the solver by Newton iterations at the current state, from
  /// the inputs it has (the kept drones' plans after a resize).
  const ControlOutput& update(double t, const std::vector<Vec6>& drone_states,
                              const std::vector<Vec6>& obstacle_states);
  const ControlOutput& output() const { return out_; }
  const SolveInfo& initInfo() const { return init_info_; }
  const CmscgmresSolver& solver() const { return *solver_; }
  /// Drops every drone's plan: the next update initialises again from the braking guess (as after
  /// a failed solve). The plan check calls it when a drone's plan stays unsafe.
  void dropWarmStart();
  const OptimalControlProblem& problem() const { return *problem_; }
  const PairSet& pairSet() const { return *pair_set_; }
  const PairAvoidanceSettings& pairSettings() const { return pair_settings_; }
  /// Time constant of the drones' own hover (FailsafeSettings): a drone without a plan (first
  /// solve, restart, joining) starts its Newton solve from the inputs of that hover.
  void setHoverTimeConstant(double tau) { hover_time_constant_ = tau; }
  const std::optional<ArenaSettings>& arena() const { return arena_; }
  /// Predicted position of drone i at stage k of the horizon.
  Vec3 predictedPosition(int drone, int stage) const;

 private:
  /// Fault injection in tests (a poisoned warm start): test/fleet_test_access.hpp, never installed.
  friend struct FleetControllerTestAccess;
  /// Builds problem, cost terms and solver for specs_. With a previous build, the inputs of the
  /// drones that stay (matched by id) become the new solver's initial guess.
  void build();
  void guessBraking();

  std::vector<DroneSpec> specs_;
  std::vector<ObstacleSpec> obstacles_;
  PairAvoidanceSettings pair_settings_;
  SolverSettings settings_;
  std::vector<DroneCostFactory> drone_costs_;
  std::optional<ArenaSettings> arena_;

  std::unique_ptr<OptimalControlProblem> problem_;
  std::vector<int> drone_blocks_, obstacle_blocks_;
  std::vector<DroneModelPtr> drone_models_;  ///< per drone, from DroneModelRegistry
  std::vector<int> built_ids_;               ///< drone ids in the current problem, by index
  std::vector<std::shared_ptr<QuadraticTrackingCost>> tracking_;
  std::vector<Vec6> targets_;
  /// Per drone: the saturating model when the bounds are a saturation, else null.
  std::vector<std::shared_ptr<const SaturatedInputModel>> saturated_;
  std::shared_ptr<PairSet> pair_set_;
  std::unique_ptr<PairPruner> pruner_;
  std::unique_ptr<CmscgmresSolver> solver_;
  Vec x0_;
  Vec guess_;                       ///< the solver's initial guess of the inputs (sized at build)
  std::vector<char> has_estimate_;  ///< per drone: x0_ holds its model's last estimate
  std::vector<Vec4> applied_;       ///< per drone: the command flown since the last update
  double last_t_ = 0.0;
  Vec rollout_x_, rollout_dx_;  ///< guessBraking's scratch (DroneModel::kMaxStates)
  ControlOutput out_;
  SolveInfo init_info_;
  std::vector<char> warm_;  ///< per drone: its inputs are a plan (kept or solved), not a guess
  double hover_time_constant_ = FailsafeSettings{}.hover_time_constant;
};

}  // namespace fleetmpc
