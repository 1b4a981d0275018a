#pragma once
#include <memory>
#include <vector>

#include "fleetmpc/core/cmscgmres.hpp"
#include "fleetmpc/core/saturated_input_model.hpp"
#include "fleetmpc/fleet/scenario.hpp"

namespace fleetmpc {

/// What the controller did in one update.
struct ControlOutput {
  SolveInfo info;
  std::vector<Vec4> commands;  ///< per drone, always within its bounds (hover on failure)
  std::vector<Vec4> raw_inputs;  ///< the solver's first inputs before clamping
  bool hover_failsafe = false;   ///< the solve failed: hover commanded, warm start reset
};

/// The centralised NMPC controller: one OCP over all drones (blocks of the stacked state) and the
/// obstacles carried as states, solved by one CmscgmresSolver. With one drone and no obstacles it
/// is the paper's position controller.
class FleetController {
 public:
  FleetController(const std::vector<DroneSpec>& drones, const std::vector<ObstacleSpec>& obstacles,
                  const SigmoidParams& pair_sigmoid, const SolverSettings& settings);

  int droneCount() const { return static_cast<int>(drone_blocks_.size()); }
  void setTarget(int drone, const Vec6& target);
  /// One control update at time t. drone_states: measured state per drone; obstacle_states:
  /// [position, velocity] per obstacle. The first call (and any call after a failure)
  /// initialises the solver by Newton iterations at the current state.
  const ControlOutput& update(double t, const std::vector<Vec6>& drone_states,
                              const std::vector<Vec6>& obstacle_states);
  const ControlOutput& output() const { return out_; }
  const SolveInfo& initInfo() const { return init_info_; }
  const CmscgmresSolver& solver() const { return *solver_; }
  const OptimalControlProblem& problem() const { return problem_; }
  /// Predicted position of drone i at stage k of the horizon.
  Vec3 predictedPosition(int drone, int stage) const;

 private:
  OptimalControlProblem problem_;
  std::vector<int> drone_blocks_, obstacle_blocks_;
  std::vector<std::shared_ptr<QuadraticTrackingCost>> tracking_;
  std::vector<Vec4> umin_, umax_;
  /// Per drone: the saturating model when the bounds are a saturation, else null.
  std::vector<std::shared_ptr<const SaturatedInputModel>> saturated_;
  std::unique_ptr<CmscgmresSolver> solver_;
  Vec x0_;
  ControlOutput out_;
  SolveInfo init_info_;
};

}  // namespace fleetmpc
