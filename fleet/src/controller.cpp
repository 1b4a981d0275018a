#include "fleetmpc/fleet/controller.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace fleetmpc {

FleetController::FleetController(const std::vector<DroneSpec>& drones,
                                 const std::vector<ObstacleSpec>& obstacles,
                                 const PairAvoidanceSettings& pairs, const SolverSettings& settings,
                                 std::vector<DroneCostFactory> drone_costs,
                                 std::optional<ArenaSettings> arena)
    : specs_(drones),
      obstacles_(obstacles),
      pair_settings_(pairs),
      settings_(settings),
      drone_costs_(std::move(drone_costs)),
      arena_(std::move(arena)) {
  settings_.validate();
  pair_settings_.sigmoid.validate();
  for (std::size_t i = 0; i < specs_.size(); ++i) {
    for (std::size_t j = 0; j < i; ++j) {
      if (specs_[i].id == specs_[j].id) {
        throw std::invalid_argument("FleetController: duplicate drone id " +
                                    std::to_string(specs_[i].id));
      }
    }
  }
  for (const DroneSpec& d : specs_) {
    targets_.push_back(d.targets.empty() ? d.initial_state : d.targets.front().state);
  }
  build();
}

int FleetController::indexOf(int id) const {
  for (std::size_t i = 0; i < specs_.size(); ++i) {
    if (specs_[i].id == id) return static_cast<int>(i);
  }
  return -1;
}

void FleetController::addDrone(const DroneSpec& spec) {
  if (indexOf(spec.id) >= 0) {
    throw std::invalid_argument("FleetController::addDrone: drone id " + std::to_string(spec.id) +
                                " is already in the fleet");
  }
  specs_.push_back(spec);
  targets_.push_back(spec.targets.empty() ? spec.initial_state : spec.targets.front().state);
  build();
}

void FleetController::removeDrone(int id) {
  const int i = indexOf(id);
  if (i < 0) {
    throw std::invalid_argument("FleetController::removeDrone: no drone with id " +
                                std::to_string(id));
  }
  specs_.erase(specs_.begin() + i);
  targets_.erase(targets_.begin() + i);
  build();
}

DroneCostFactory eachDrone(std::function<CostTermPtr(int x_offset)> make) {
  return [make = std::move(make)](const std::vector<int>& drone_x_offsets) {
    std::vector<CostTermPtr> terms;
    for (int off : drone_x_offsets) terms.push_back(make(off));
    return terms;
  };
}

void FleetController::build() {
  // The inputs of the previous problem, to seed the drones that stay.
  std::unique_ptr<CmscgmresSolver> previous = std::move(solver_);
  std::unique_ptr<OptimalControlProblem> previous_problem = std::move(problem_);
  const std::vector<int> previous_ids = built_ids_;
  std::vector<int> previous_u_offsets;
  for (int b : drone_blocks_) previous_u_offsets.push_back(previous_problem->blocks()[b].u_offset);

  problem_ = std::make_unique<OptimalControlProblem>();
  drone_blocks_.clear();
  obstacle_blocks_.clear();
  tracking_.clear();
  saturated_.clear();
  built_ids_.clear();
  pair_set_ = std::make_shared<PairSet>();
  drone_models_.clear();
  for (const DroneSpec& d : specs_) {
    DroneModelPtr drone_model = d.model.create();  // the registry's (DroneModelRegistry)
    drone_models_.push_back(drone_model);
    DynamicsModelPtr model = drone_model;
    std::shared_ptr<const SaturatedInputModel> sat;
    if (d.bound_method == "saturation") {
      sat = std::make_shared<SaturatedInputModel>(model, d.umin, d.umax, d.saturation_knee);
      model = sat;
    } else if (d.bound_method != "dummy") {
      throw std::invalid_argument("FleetController: unknown bound method '" + d.bound_method + "'");
    }
    saturated_.push_back(sat);
    drone_blocks_.push_back(problem_->addBlock(model));
    built_ids_.push_back(d.id);
  }
  auto point = std::make_shared<ConstantVelocityPoint>();
  for (std::size_t j = 0; j < obstacles_.size(); ++j) {
    obstacle_blocks_.push_back(problem_->addBlock(point));
  }
  const auto& blocks = problem_->blocks();
  for (std::size_t i = 0; i < specs_.size(); ++i) {
    const DroneSpec& d = specs_[i];
    const auto& b = blocks[drone_blocks_[i]];
    pair_set_->x_offsets.push_back(b.x_offset);
    // The weights are on the measured six states; a model's internal ones are not tracked.
    auto tracking = std::make_shared<QuadraticTrackingCost>(b.x_offset, b.u_offset, d.q, d.r, d.qf,
                                                            DroneModel::kPsi);
    tracking->setTarget(targets_[i]);
    tracking_.push_back(tracking);
    problem_->addCost(tracking);
    if (!saturated_[i]) {
      problem_->addCost(std::make_shared<InputBoundCost>(b.u_offset, d.umin, d.umax, d.bounds));
    }
    if (arena_) {
      problem_->addCost(std::make_shared<BoxWallCost>(b.x_offset, arena_->innerMin(),
                                                      arena_->innerMax(), arena_->wall_weight));
    }
    for (std::size_t j = 0; j < obstacles_.size(); ++j) {
      problem_->addCost(SigmoidAvoidanceCost::betweenStates(
          b.x_offset, blocks[obstacle_blocks_[j]].x_offset, obstacles_[j].sigmoid));
    }
  }
  if (!specs_.empty()) {
    std::vector<int> drone_x_offsets;
    for (int b : drone_blocks_) drone_x_offsets.push_back(blocks[b].x_offset);
    for (const DroneCostFactory& make : drone_costs_) {
      for (CostTermPtr& term : make(drone_x_offsets)) {
        if (!term)
          throw std::invalid_argument("FleetController: a drone cost factory returned null");
        problem_->addCost(std::move(term));
      }
    }
  }
  pair_set_->setAllPairs();  // reserves room for every pair: pruning never allocates
  if (specs_.size() > 1) {
    // With the right-hand rule: both pair terms in one pass (one exponential per pair).
    if (pair_settings_.lateral_bias > 0.0) {
      problem_->addCost(std::make_shared<PairAvoidanceCost>(pair_set_, pair_settings_.sigmoid,
                                                            pair_settings_.lateral_bias));
    } else {
      problem_->addCost(std::make_shared<PairwiseSigmoidCost>(pair_set_, pair_settings_.sigmoid));
    }
  }
  pruner_ = std::make_unique<PairPruner>(
      droneCount(), sigmoidCutoffDistance(pair_settings_.sigmoid), pair_settings_.pruning_slack);
  x0_ = Vec::Zero(problem_->nx());
  // The estimates of the models' internal states start anew (at the next measurement).
  has_estimate_.assign(specs_.size(), 0);
  applied_.assign(specs_.size(), Vec4::Zero());
  rollout_x_ = Vec::Zero(DroneModel::kMaxStates);
  rollout_dx_ = Vec::Zero(DroneModel::kMaxStates);
  out_.commands.assign(specs_.size(), Vec4::Zero());
  out_.raw_inputs.assign(specs_.size(), Vec4::Zero());
  warm_.assign(specs_.size(), 0);
  if (specs_.empty()) return;  // nothing to solve until a drone joins
  solver_ = std::make_unique<CmscgmresSolver>(problem_.get(), settings_);
  guess_ = Vec::Zero(settings_.stages * problem_->nu());
  if (previous) {
    // Warm start: the kept drones' planned inputs, hover for the new ones; initialize() at the
    // next update polishes this guess by Newton iterations instead of starting from zeros. The
    // previous solver need not have run: two resizes between updates keep the plans too.
    guess_.setZero();
    Vec& u = guess_;
    const int nu_old = previous->nu(), nu_new = problem_->nu();
    for (std::size_t i = 0; i < specs_.size(); ++i) {
      for (std::size_t k = 0; k < previous_ids.size(); ++k) {
        if (previous_ids[k] != specs_[i].id) continue;
        warm_[i] = 1;
        const int from = previous_u_offsets[k], to = blocks[drone_blocks_[i]].u_offset;
        for (int stage = 0; stage < settings_.stages; ++stage) {
          u.segment<4>(stage * nu_new + to) = previous->inputs().segment<4>(stage * nu_old + from);
        }
      }
    }
    solver_->setInitialGuess(guess_);
  }
}

void FleetController::guessBraking() {
  // A drone without a plan of its own (a first solve, a restart, a joining drone) starts from its
  // braking: the inputs of its own hover along the horizon. Newton starts where a manager death
  // would leave the drone, not from inputs that let it coast (zero input keeps its speed for
  // seconds), so a first solve that stops early is a braking plan.
  guess_ = solver_->inputs();  // same size: no allocation
  Vec& u = guess_;
  const auto& blocks = problem_->blocks();
  const double dtau = solver_->dtau();
  for (std::size_t i = 0; i < specs_.size(); ++i) {
    if (warm_[i] || saturated_[i]) continue;  // saturation: inputs are not in u's space
    const DroneModel& m = *drone_models_[i];
    const auto& b = blocks[drone_blocks_[i]];
    const int nx = m.nx();
    // Explicit Euler over the horizon's stages on the drone's own model, from its estimate.
    double* x = rollout_x_.data();
    double* dx = rollout_dx_.data();
    std::copy(x0_.data() + b.x_offset, x0_.data() + b.x_offset + nx, x);
    for (int stage = 0; stage < settings_.stages; ++stage) {
      const Vec4 h = m.hoverInput(rollout_x_.head(nx), hover_time_constant_);
      u.segment<4>(stage * problem_->nu() + b.u_offset) = h;
      m.fKernel(x, h.data(), dx, nullptr);
      for (int k = 0; k < nx; ++k) x[k] += dtau * dx[k];
    }
  }
  solver_->setInitialGuess(guess_);
}

void FleetController::setAppliedCommands(const std::vector<Vec4>& commands) {
  if (commands.size() != applied_.size()) {
    throw std::invalid_argument(
        "FleetController::setAppliedCommands: " + std::to_string(commands.size()) +
        " commands for a fleet of " + std::to_string(applied_.size()) + " drones");
  }
  std::copy(commands.begin(), commands.end(), applied_.begin());
}

void FleetController::dropWarmStart() {
  if (!solver_) return;
  solver_->reset();
  warm_.assign(specs_.size(), 0);
}

void FleetController::setTarget(int drone, const Vec6& target) {
  targets_.at(drone) = target;  // the tracked point (target or carrot) is set at the next update
}

Vec3 FleetController::predictedPosition(int drone, int stage) const {
  const int off = problem_->blocks()[drone_blocks_.at(drone)].x_offset;
  return solver_->states().segment<3>(stage * problem_->nx() + off);
}

const ControlOutput& FleetController::update(double t, const std::vector<Vec6>& drone_states,
                                             const std::vector<Vec6>& obstacle_states) {
  const auto& blocks = problem_->blocks();
  if (drone_states.size() != drone_blocks_.size() ||
      obstacle_states.size() != obstacle_blocks_.size()) {
    throw std::invalid_argument("FleetController::update: " + std::to_string(drone_states.size()) +
                                " drone and " + std::to_string(obstacle_states.size()) +
                                " obstacle states for a fleet of " +
                                std::to_string(drone_blocks_.size()) + " drones and " +
                                std::to_string(obstacle_blocks_.size()) + " obstacles");
  }
  if (!solver_) {
    out_ = ControlOutput{};
    return out_;
  }
  // The solver's workers wake while the estimates and the pair search run (no-op on one thread).
  solver_->wakeThreads();
  // Each model's state from the measurement: the measured six, and the internal states
  // estimated by the model's observer from its previous estimate and the command applied since.
  const double dt_meas = t - last_t_;
  for (std::size_t i = 0; i < drone_blocks_.size(); ++i) {
    const auto& b = blocks[drone_blocks_[i]];
    auto xi = x0_.segment(b.x_offset, b.model->nx());
    if (has_estimate_[i] && dt_meas > 0.0) {
      drone_models_[i]->estimate(drone_states[i], xi, applied_[i], dt_meas, xi);
    } else {
      drone_models_[i]->initialEstimate(drone_states[i], xi);
    }
    has_estimate_[i] = 1;
  }
  last_t_ = t;
  for (std::size_t j = 0; j < obstacle_blocks_.size(); ++j) {
    x0_.segment<6>(blocks[obstacle_blocks_[j]].x_offset) = obstacle_states[j];
  }
  const double carrot = pair_settings_.approach_distance;
  for (std::size_t i = 0; i < drone_blocks_.size(); ++i) {
    Vec6 tracked = targets_[i];
    const Vec3 e = targets_[i].head<3>() - drone_states[i].head<3>();
    const double dist = e.norm();
    if (carrot > 0.0 && dist > carrot)
      tracked.head<3>() = drone_states[i].head<3>() + (carrot / dist) * e;
    tracking_[i]->setTarget(tracked);
  }
  if (!solver_->initialized()) {
    guessBraking();
    // Newton from far away can move the plans anywhere: every pair takes part.
    pair_set_->setAllPairs();
    init_info_ = solver_->initialize(t, x0_);
  }
  if (pair_settings_.pruning) {
    pruner_->findPairs(solver_->states(), problem_->nx(), settings_.stages, pair_set_->x_offsets,
                       &pair_set_->pairs);
  } else if (static_cast<int>(pair_set_->pairs.size()) != droneCount() * (droneCount() - 1) / 2) {
    pair_set_->setAllPairs();
  }
  out_.active_pairs = static_cast<int>(pair_set_->pairs.size());
  out_.info = solver_->update(t, x0_);
  // An inaccurate update (converged mode, budget spent) is applied: it is the best point
  // reached, at least the continuation's.
  out_.hover_failsafe =
      out_.info.status != SolveStatus::kOk && out_.info.status != SolveStatus::kInaccurate;
  const Vec& u = solver_->inputs();
  for (std::size_t i = 0; i < drone_blocks_.size(); ++i) {
    out_.raw_inputs[i] = u.segment<4>(blocks[drone_blocks_[i]].u_offset);
    if (saturated_[i]) {
      const Vec4 w = out_.raw_inputs[i];
      saturated_[i]->applyToInputs(w, out_.raw_inputs[i]);
    }
    const DroneSpec& d = specs_[i];
    out_.commands[i] = out_.hover_failsafe
                           ? Vec4::Zero()
                           : Vec4(out_.raw_inputs[i].cwiseMax(d.umin).cwiseMin(d.umax));
  }
  // What the drones fly until the next update, for the observers (setAppliedCommands replaces
  // it where the caller changed a command): the command, or their own hover on a failure.
  for (std::size_t i = 0; i < drone_blocks_.size(); ++i) {
    const auto& b = blocks[drone_blocks_[i]];
    applied_[i] = out_.hover_failsafe
                      ? drone_models_[i]->hoverInput(x0_.segment(b.x_offset, b.model->nx()),
                                                     hover_time_constant_)
                      : out_.commands[i];
  }
  // A failed solve drops the warm start; the next update starts again from a Newton solve.
  if (out_.hover_failsafe) {
    solver_->reset();
    warm_.assign(specs_.size(), 0);
  } else {
    warm_.assign(specs_.size(), 1);
  }
  return out_;
}

}  // namespace fleetmpc
