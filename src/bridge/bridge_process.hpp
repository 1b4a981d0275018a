#pragma once
// `fleetmpc bridge ardrone|tello`: one process per drone between the fleet manager (DDS:
// VelocityCommand in, DroneHealth out) and the drone's own UDP protocol. BridgeLogic decides;
// this file talks.
#include <string>

#include "bridge_logic.hpp"
#include "service_config.hpp"

namespace fleetmpc::bridge {

enum class DroneKind { kArdrone, kTello };

struct BridgeOptions {
  DroneKind kind = DroneKind::kArdrone;
  int drone_id = 0;
  std::string ip;          ///< the drone's IPv4 address
  int command_port = 0;    ///< the drone's command port (0: 5556 AR.Drone AT, 8889 Tello)
  int telemetry_port = 0;  ///< AR.Drone: the drone's navdata port (0: 5554); Tello: the local port
                           ///< its state string comes to (0: 8890)
  std::string local_ip = "0.0.0.0";  ///< where the bridge's sockets bind
  double period_s = 0.03;        ///< [s] command period (AR.Drone: PCMD every 30 ms), [0.01, 0.1]
  double land_timeout_s = 10.0;  ///< after SIGINT: wait this long for the drone to report landed
  double duration_s = 0.0;       ///< stop after this long (tests); 0: until a signal
  BridgeSettings logic;
  bool quiet = false;
};

struct BridgeReport {
  long ticks = 0, commands = 0, watchdog_hovers = 0, bad_datagrams = 0;
  FlyingState final_state = FlyingState::kUnknown;
};

/// Runs until duration, or SIGINT/SIGTERM: then lands (when airborne) and returns once the drone
/// reports landed or land_timeout passed. std::runtime_error / std::invalid_argument on set-up
/// faults (address, socket, DDS), naming them.
BridgeReport runBridge(const service::FleetConfig& config, const BridgeOptions& options);

}  // namespace fleetmpc::bridge
