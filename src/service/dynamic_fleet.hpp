#pragma once
// The fleet controller over a changing set of drones.
#include <memory>
#include <vector>

#include "fleetmpc/fleet/controller.hpp"
#include "fleetmpc/fleet/scenario.hpp"

namespace fleetmpc::service {

/// The FleetController over the drones that are in the OCP now, resized in place: a drone that
/// joins is appended (FleetController::addDrone), one that leaves is removed (removeDrone), and
/// the other drones keep their planned inputs as the warm start of the next update (which polishes
/// it by Newton iterations).
///
/// Stale drones are static obstacles for the others. FleetController has its obstacles fixed at
/// construction, so the obstacles are slots: the scenario's obstacles, then `obstacleSlots()`
/// slots for stale drones. A slot without a stale drone is parked far away (parkedObstacle()),
/// where the sigmoid and its gradient are exactly zero, so it changes nothing but the solve time.
/// The controller is rebuilt (a fresh solve, no warm start) only when more drones are stale at
/// once than there are slots; the slots then stay for later. Resizing allocates; updates do not.
class DynamicFleet {
 public:
  /// `scenario` gives each drone's spec (model, weights, bounds) by id and the fixed obstacles.
  /// drone_costs: extra per-drone terms (the map's), in every controller built.
  explicit DynamicFleet(const Scenario& scenario, std::vector<DroneCostFactory> drone_costs = {});

  /// Index of the spec with this id, or -1 for a drone the configuration does not know.
  int specIndex(int drone_id) const;
  const DroneSpec& spec(int spec_index) const { return scenario_.drones[spec_index]; }

  /// Sets the membership: the specs in the OCP (a set: any order, no duplicates) and the number of
  /// static obstacles for stale drones (avoided with the pair sigmoid). True when either changed.
  /// Afterwards members() lists the specs in the controller's order, which is the order of
  /// update()'s drone states and of setTarget's index: the kept drones in their old order, then
  /// the drones that joined.
  bool setMembers(const std::vector<int>& spec_indices, int extra_obstacles);
  const std::vector<int>& members() const { return members_; }
  bool empty() const { return members_.empty(); }
  /// FleetController constructions (the first one, or more stale drones than obstacle slots).
  int rebuilds() const { return rebuilds_; }
  /// Drones added or removed in place.
  int inPlaceResizes() const { return in_place_resizes_; }
  int obstacleSlots() const { return obstacle_slots_; }

  void setTarget(int member, const Vec6& target) { controller_->setTarget(member, target); }
  /// drone_states: per member, in members() order. obstacles: the scenario's obstacles first
  /// ([position, velocity], advanced by the caller), then one [position, 0] per stale drone
  /// (extra_obstacles of them); the free slots are parked here. Precondition: !empty().
  const ControlOutput& update(double t, const std::vector<Vec6>& drone_states,
                              const std::vector<Vec6>& obstacles);
  const FleetController& controller() const { return *controller_; }
  /// Between updates, for fault injection in tests (ManagerOptions::before_update).
  FleetController& mutableController() { return *controller_; }
  int fixedObstacles() const { return static_cast<int>(scenario_.obstacles.size()); }

  /// Where a free obstacle slot is parked: far beyond any accepted state (StateLimits), so the
  /// sigmoid underflows to exactly zero for every drone.
  static Vec6 parkedObstacle();

 private:
  void rebuild(const std::vector<int>& spec_indices, int obstacle_slots);

  Scenario scenario_;
  std::vector<int> members_;
  int extra_obstacles_ = 0;
  int obstacle_slots_ = 0;
  int rebuilds_ = 0;
  int in_place_resizes_ = 0;
  std::vector<Vec6> obstacles_;  ///< fixed + slots, capacity reserved at a rebuild
  std::unique_ptr<FleetController> controller_;
  std::vector<DroneCostFactory> drone_costs_;
};

}  // namespace fleetmpc::service
