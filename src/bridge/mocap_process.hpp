#pragma once
// `fleetmpc mocap`: motion-capture poses (ROS 2 geometry_msgs/PoseStamped on
// rt/<service.ros2.prefix><id>/pose, what any ROS 2 mocap node publishes) become each drone's
// DroneState (MocapFilter: sanity checks, alpha-beta velocities, body frame); rejected poses and
// lost bodies publish nothing (the manager's stale logic then hovers the drone) and a DroneHealth
// event (source mocap).
#include <map>
#include <string>
#include <vector>

#include "mocap_filter.hpp"
#include "service_config.hpp"

namespace fleetmpc::bridge {

struct MocapOptions {
  std::vector<int> drones;            ///< empty: every drone of the configuration
  std::map<int, std::string> bodies;  ///< expected rigid-body name (frame_id) per drone
  MocapSettings filter;
  double duration_s = 0.0;
  bool quiet = false;
};

struct MocapReport {
  long states = 0, rejected = 0, losses = 0;
};

MocapReport runMocap(const service::FleetConfig& config, const MocapOptions& options);

}  // namespace fleetmpc::bridge
