#include "fleetmpc/fleet/controller.hpp"

#include <stdexcept>

namespace fleetmpc {

FleetController::FleetController(const std::vector<DroneSpec>& drones,
                                 const std::vector<ObstacleSpec>& obstacles,
                                 const SigmoidParams& pair_sigmoid,
                                 const SolverSettings& settings) {
  if (drones.empty()) throw std::invalid_argument("FleetController: no drones");
  for (const DroneSpec& d : drones) {
    DynamicsModelPtr model = std::make_shared<VelocityDroneModel>(d.model);
    std::shared_ptr<const SaturatedInputModel> sat;
    if (d.bound_method == "saturation") {
      sat = std::make_shared<SaturatedInputModel>(model, d.umin, d.umax, d.saturation_knee);
      model = sat;
    } else if (d.bound_method != "dummy") {
      throw std::invalid_argument("FleetController: unknown bound method '" + d.bound_method + "'");
    }
    saturated_.push_back(sat);
    drone_blocks_.push_back(problem_.addBlock(model));
  }
  auto point = std::make_shared<ConstantVelocityPoint>();
  for (std::size_t j = 0; j < obstacles.size(); ++j) {
    obstacle_blocks_.push_back(problem_.addBlock(point));
  }
  const auto& blocks = problem_.blocks();
  for (std::size_t i = 0; i < drones.size(); ++i) {
    const DroneSpec& d = drones[i];
    const auto& b = blocks[drone_blocks_[i]];
    auto tracking = std::make_shared<QuadraticTrackingCost>(b.x_offset, b.u_offset, d.q, d.r, d.qf,
                                                            VelocityDroneModel::kPsi);
    tracking->setTarget(d.targets.empty() ? Vec(d.initial_state) : Vec(d.targets.front().state));
    tracking_.push_back(tracking);
    problem_.addCost(tracking);
    if (!saturated_[i]) {
      problem_.addCost(std::make_shared<InputBoundCost>(b.u_offset, d.umin, d.umax, d.bounds));
    }
    umin_.push_back(d.umin);
    umax_.push_back(d.umax);
    for (std::size_t j = 0; j < obstacles.size(); ++j) {
      problem_.addCost(SigmoidAvoidanceCost::betweenStates(
          b.x_offset, blocks[obstacle_blocks_[j]].x_offset, obstacles[j].sigmoid));
    }
  }
  for (std::size_t i = 0; i < drones.size(); ++i) {
    for (std::size_t k = i + 1; k < drones.size(); ++k) {
      problem_.addCost(SigmoidAvoidanceCost::betweenStates(
          blocks[drone_blocks_[i]].x_offset, blocks[drone_blocks_[k]].x_offset, pair_sigmoid));
    }
  }
  solver_ = std::make_unique<CmscgmresSolver>(&problem_, settings);
  x0_ = Vec::Zero(problem_.nx());
  out_.commands.assign(drones.size(), Vec4::Zero());
  out_.raw_inputs.assign(drones.size(), Vec4::Zero());
}

void FleetController::setTarget(int drone, const Vec6& target) {
  tracking_.at(drone)->setTarget(target);
}

Vec3 FleetController::predictedPosition(int drone, int stage) const {
  const int off = problem_.blocks()[drone_blocks_.at(drone)].x_offset;
  return solver_->states().segment<3>(stage * problem_.nx() + off);
}

const ControlOutput& FleetController::update(double t, const std::vector<Vec6>& drone_states,
                                             const std::vector<Vec6>& obstacle_states) {
  const auto& blocks = problem_.blocks();
  if (drone_states.size() != drone_blocks_.size() ||
      obstacle_states.size() != obstacle_blocks_.size()) {
    throw std::invalid_argument("FleetController::update: state count does not match the fleet");
  }
  for (std::size_t i = 0; i < drone_blocks_.size(); ++i) {
    x0_.segment<6>(blocks[drone_blocks_[i]].x_offset) = drone_states[i];
  }
  for (std::size_t j = 0; j < obstacle_blocks_.size(); ++j) {
    x0_.segment<6>(blocks[obstacle_blocks_[j]].x_offset) = obstacle_states[j];
  }
  if (!solver_->initialized()) {
    init_info_ = solver_->initialize(t, x0_);
  }
  out_.info = solver_->update(t, x0_);
  out_.hover_failsafe = out_.info.status != SolveStatus::kOk;
  const Vec& u = solver_->inputs();
  for (std::size_t i = 0; i < drone_blocks_.size(); ++i) {
    out_.raw_inputs[i] = u.segment<4>(blocks[drone_blocks_[i]].u_offset);
    if (saturated_[i]) {
      const Vec4 w = out_.raw_inputs[i];
      saturated_[i]->applyToInputs(w, out_.raw_inputs[i]);
    }
    out_.commands[i] = out_.hover_failsafe
                           ? Vec4::Zero()
                           : Vec4(out_.raw_inputs[i].cwiseMax(umin_[i]).cwiseMin(umax_[i]));
  }
  // A failed solve drops the warm start; the next update starts again from a Newton solve.
  if (out_.hover_failsafe) solver_->reset();
  return out_;
}

}  // namespace fleetmpc
