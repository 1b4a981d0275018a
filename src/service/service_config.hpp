#pragma once
// The `service:` section of a FLEET.yaml (the rest is an ordinary scenario) and the mission format.
#include <algorithm>
#include <memory>
#include <string>
#include <vector>

#include "dds_support.hpp"
#include "fleetmpc/fleet/controller.hpp"
#include "fleetmpc/fleet/scenario.hpp"
#include "map_scenario.hpp"

namespace fleetmpc::service {

/// Limits a state sample must respect to be accepted (a mocap glitch or a unit error is rejected
/// instead of flown on).
struct StateLimits {
  double max_abs_position = 100.0;  ///< [m] per axis, (0, 1e4]
  double max_speed = 20.0;          ///< [m/s] |vx|, |vy|, (0, 100]
};

struct Ros2Settings {
  bool cmd_vel = false;     ///< also publish rt/<prefix><id>/cmd_vel (geometry_msgs Twist)
  bool pose_input = false;  ///< read states from rt/<prefix><id>/pose (geometry_msgs PoseStamped)
  std::string prefix = "drone";  ///< 1 to 64 characters: letters, digits, '_' and '/'
  /// cmd_vel carries the normalised inputs in [-1, 1] (false: what ardrone_autonomy expects) or,
  /// true (`cmd_vel_units: si`), what the drone's model makes of them: linear.x, linear.y the
  /// steady-state body velocities -b_f/a_f u_f, -b_s/a_s u_s [m/s] (eq. 3 holding u; a_f, a_s
  /// must be negative), linear.z = b_z u_z [m/s], angular.z = b_psi u_psi [rad/s].
  bool cmd_vel_si = false;
};

/// The Twist values of u for drone `model` (Ros2Settings::cmd_vel_si).
Vec4 cmdVelValues(const Vec4& u, const VelocityDroneParams& model, bool si);

/// service.security (README "Security"): DDS Security from the files tools/make-certs.sh makes.
/// `folder` holds ca.crt (the identity and the permissions CA), governance.p7s and, per identity
/// NAME, NAME.crt, NAME.key, NAME-permissions.p7s; the explicit keys override the folder's files
/// (identity_certificate, private_key and permissions together: one identity for every process
/// that reads this file, unless a process names another with --identity). Paths relative to the
/// FLEET.yaml (loadFleetConfig). All empty: security off.
struct SecuritySettings {
  std::string folder;
  std::string identity_ca, identity_certificate, private_key;
  std::string permissions_ca, governance, permissions;
  bool enabled() const {
    return !(folder + identity_ca + identity_certificate + private_key + permissions_ca +
             governance + permissions)
                .empty();
  }
};

/// Settings of the DDS layer. Ranges in comments; FLEET.yaml keys have the same names.
struct ServiceSettings {
  int domain_id = 0;                       ///< [0, 230]: ports are 7400 + 250 * domain + ...
  std::string topic_prefix = "fleetmpc/";  ///< 1 to 64 characters: letters, digits, '_' and '/'
  int manager_id = 0;                      ///< FleetStatus key, [0, 2^30]
  double state_rate = 100.0;               ///< [Hz] simulator state publication, [1, 1000]
  double stale_after = 0.3;    ///< [s] (0, 5] older state: hover, static obstacle for the others
  double state_timeout = 1.0;  ///< [s] [stale_after, 60] older state: the drone leaves
  double watchdog = 0.25;  ///< [s] (0, 5] drones hover by themselves without a command this long
  /// [s] (0, 60], at least 2 / state_rate: state writers' MANUAL_BY_TOPIC lease
  double liveliness_lease = 0.5;
  double sim_latency = 0.0;  ///< [s] [0, 1] simulator: state measurement delay
  /// The drones' source timestamps are on the manager's wall clock (one machine, or clocks
  /// synchronised by PTP/NTP to well below stale_after): a state's age is then counted from its
  /// stamp, not from when the manager took it (a sample that waited in a reader is old). false:
  /// from the take time only.
  bool shared_clock = true;
  /// service.bridged_drones: the drones flown through a bridge (`fleetmpc bridge`, or a driver
  /// that publishes DroneHealth). Until its bridge's first health sample arrives such a drone is
  /// planned silent (hover commands, an obstacle at its braking envelope): nobody may be flying
  /// its commands yet. all_bridged: every drone; else the ids listed (configured drones only).
  bool all_bridged = false;
  std::vector<int> bridged_drones;
  bool bridged(int id) const {
    return all_bridged ||
           std::find(bridged_drones.begin(), bridged_drones.end(), id) != bridged_drones.end();
  }
  StateLimits limits;
  Ros2Settings ros2;
  /// Target journal of `serve` (journal.hpp); relative paths are resolved against the FLEET.yaml's
  /// folder by loadFleetConfig. Empty: the default path (serve --journal / --no-journal override).
  std::string journal;
  SecuritySettings security;
  /// The identity of this process (--identity NAME: the folder's NAME.* files); empty: the
  /// explicit identity keys, else the role's default (resolveSecurity).
  std::string identity;
};

/// The security files of a process of `role_identity` (manager, sim, drone-<id>, client-...)
/// under `s`: s.identity when given, else the explicit identity keys, else role_identity, from
/// s.security.folder. Every file must be readable: else ConfigError("PATH: cannot read the ...").
/// Security off: no files (an identity given then is an error: no unsecured fallback).
SecurityFiles resolveSecurity(const ServiceSettings& s, const std::string& role_identity);

/// A FLEET.yaml: the scenario (drones, models, weights, solver, plant) plus the service section.
struct FleetConfig {
  Scenario scenario;
  ServiceSettings service;
  /// The scenario's map: (loadFleetConfig loads it): the map term over its drones the manager adds
  /// to its controller, as `fleetmpc run` does. Empty without a map.
  std::vector<DroneCostFactory> drone_costs;
  std::string map_source;  ///< the map file or spec, for messages; empty without a map
  /// The map with its path planner (buildPlanner over the arena): the manager's target checks,
  /// global paths and plan check. Null without a map.
  std::shared_ptr<const ScenarioMap> map;
  double controlPeriod() const { return scenario.solver.sampling_period; }
};

/// Reads FLEET.yaml. Errors throw ConfigError("FILE: KEY: fault (value)"); unknown keys and keys
/// given twice too. service.control_period [s], in [0.005, 1], when given, sets the solver's
/// sampling period. A map: section is
/// loaded (paths relative to the file; a bad map throws MapError naming it). parseFleetConfig
/// has no file to resolve a map against and refuses one.
FleetConfig loadFleetConfig(const std::string& path);
FleetConfig parseFleetConfig(const std::string& yaml_text, const std::string& source);

/// A timed target for one drone (mission time t from the mission start).
struct MissionStep {
  double t = 0.0;
  Vec6 state = Vec6::Zero();
};
struct MissionDrone {
  int id = 0;
  std::vector<MissionStep> steps;  ///< increasing t, at most kMaxMissionSteps
};
struct Mission {
  std::string name;
  std::vector<MissionDrone> drones;
};
constexpr int kMaxMissionSteps = 32;  ///< the target topic's history depth

Mission loadMission(const std::string& path);
Mission parseMission(const std::string& yaml_text, const std::string& source);

}  // namespace fleetmpc::service
