#include "dynamic_fleet.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace fleetmpc::service {
namespace {

bool contains(const std::vector<int>& v, int x) {
  return std::find(v.begin(), v.end(), x) != v.end();
}

}  // namespace

DynamicFleet::DynamicFleet(const Scenario& scenario, std::vector<DroneCostFactory> drone_costs)
    : scenario_(scenario), drone_costs_(std::move(drone_costs)) {}

Vec6 DynamicFleet::parkedObstacle() {
  // 100 km up, accepted states are within +-max_abs_position (default 100 m): the sigmoid
  // 1 / (1 + exp(a (r^2 - d^2))) underflows to exactly 0 for any sharpness a above ~1e-7.
  return (Vec6() << 0.0, 0.0, 1.0e5, 0.0, 0.0, 0.0).finished();
}

int DynamicFleet::specIndex(int drone_id) const {
  for (std::size_t i = 0; i < scenario_.drones.size(); ++i) {
    if (scenario_.drones[i].id == drone_id) return static_cast<int>(i);
  }
  return -1;
}

void DynamicFleet::rebuild(const std::vector<int>& spec_indices, int obstacle_slots) {
  std::vector<DroneSpec> drones;
  for (int i : spec_indices) drones.push_back(scenario_.drones.at(i));
  std::vector<ObstacleSpec> obstacles = scenario_.obstacles;
  for (int j = 0; j < obstacle_slots; ++j) {
    ObstacleSpec o;
    o.sigmoid = scenario_.pair_avoidance.sigmoid;
    obstacles.push_back(o);
  }
  controller_.reset();  // the old one's memory first
  controller_ = std::make_unique<FleetController>(drones, obstacles, scenario_.pair_avoidance,
                                                  scenario_.solver, drone_costs_, scenario_.arena);
  controller_->setHoverTimeConstant(scenario_.failsafe.hover_time_constant);
  members_ = spec_indices;
  members_.reserve(scenario_.drones.size());
  obstacle_slots_ = obstacle_slots;
  obstacles_.clear();
  obstacles_.reserve(obstacles.size());
  ++rebuilds_;
}

bool DynamicFleet::setMembers(const std::vector<int>& spec_indices, int extra_obstacles) {
  if (extra_obstacles < 0) throw std::invalid_argument("DynamicFleet: negative obstacle count");
  bool same = spec_indices.size() == members_.size() && extra_obstacles == extra_obstacles_;
  for (std::size_t k = 0; same && k < spec_indices.size(); ++k)
    same = contains(members_, spec_indices[k]);
  if (same) return false;
  extra_obstacles_ = extra_obstacles;
  if (!controller_ && spec_indices.empty()) return true;  // nothing to control yet
  bool kept_any = false;
  for (int i : members_) kept_any = kept_any || contains(spec_indices, i);
  // A new obstacle slot, or no plan to keep (first drones, or all replaced): build anew.
  if (!controller_ || extra_obstacles > obstacle_slots_ || (!kept_any && !spec_indices.empty())) {
    rebuild(spec_indices, std::max(extra_obstacles, obstacle_slots_));
    return true;
  }
  // In place: the drones that stay keep their planned inputs.
  for (std::size_t k = members_.size(); k-- > 0;) {
    if (contains(spec_indices, members_[k])) continue;
    controller_->removeDrone(scenario_.drones.at(members_[k]).id);
    members_.erase(members_.begin() + static_cast<std::ptrdiff_t>(k));
    ++in_place_resizes_;
  }
  for (int i : spec_indices) {
    if (contains(members_, i)) continue;
    controller_->addDrone(scenario_.drones.at(i));
    members_.push_back(i);
    ++in_place_resizes_;
  }
  return true;
}

const ControlOutput& DynamicFleet::update(double t, const std::vector<Vec6>& drone_states,
                                          const std::vector<Vec6>& obstacles) {
  const std::size_t expected =
      scenario_.obstacles.size() + static_cast<std::size_t>(extra_obstacles_);
  if (obstacles.size() != expected) {
    throw std::invalid_argument("DynamicFleet::update: " + std::to_string(obstacles.size()) +
                                " obstacle states, expected " + std::to_string(expected));
  }
  if (extra_obstacles_ == obstacle_slots_) return controller_->update(t, drone_states, obstacles);
  obstacles_.assign(obstacles.begin(), obstacles.end());  // within the reserved capacity
  obstacles_.resize(scenario_.obstacles.size() + static_cast<std::size_t>(obstacle_slots_),
                    parkedObstacle());
  return controller_->update(t, drone_states, obstacles_);
}

}  // namespace fleetmpc::service
