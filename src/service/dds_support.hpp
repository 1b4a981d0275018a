#pragma once
// Thin RAII and QoS layer over the Cyclone DDS C API, shared by the service commands. The QoS of
// every topic is chosen here, once (README "DDS service": the table and the reasons).
#include <dds/dds.h>

#include <atomic>
#include <cstdint>
#include <string>

#include "FleetTypes.h"
#include "Ros2Geometry.h"
#include "fleetmpc/core/types.hpp"

namespace fleetmpc::service {

/// Routes Cyclone DDS's own log lines (warnings, errors: e.g. one per malformed datagram) through
/// a LogLimiter: at most 5 a second per logging site, then "N more dds_<function>:<line> events
/// in the last S s". Installed once, by the first FleetTopics. flushDdsLog prints the summaries
/// of ended windows (the manager's loop calls it; otherwise the next DDS line does).
void installDdsLogLimiter();
void flushDdsLog(double now_s);

/// Throws std::runtime_error("what: DDS error text") when rc is a DDS error code.
dds_return_t ddsCheck(dds_return_t rc, const char* what);

/// Owns one DDS entity (participant, topic, reader, writer, waitset, condition).
class Entity {
 public:
  Entity() = default;
  explicit Entity(dds_entity_t e) : e_(e) {}
  Entity(const Entity&) = delete;
  Entity& operator=(const Entity&) = delete;
  Entity(Entity&& o) noexcept : e_(o.e_) { o.e_ = 0; }
  Entity& operator=(Entity&& o) noexcept;
  ~Entity();
  dds_entity_t get() const { return e_; }
  operator dds_entity_t() const { return e_; }  // NOLINT: used where the C API wants the handle

 private:
  dds_entity_t e_ = 0;
};

/// Topic names. ROS 2 topics follow the rt/ convention (`/x/cmd_vel` is DDS `rt/x/cmd_vel`).
struct TopicNames {
  std::string prefix = "fleetmpc/";
  std::string state() const { return prefix + "drone_state"; }
  std::string target() const { return prefix + "drone_target"; }
  std::string command() const { return prefix + "velocity_command"; }
  std::string status() const { return prefix + "fleet_status"; }
  std::string plan() const { return prefix + "predicted_plan"; }
  std::string operatorCommand() const { return prefix + "operator_command"; }
  std::string health() const { return prefix + "drone_health"; }
};
std::string ros2CmdVelTopic(const std::string& ros_prefix, int drone_id);
std::string ros2PoseTopic(const std::string& ros_prefix, int drone_id);

enum class Role { kReader, kWriter };
/// The QoS of each topic, per side. Durations in seconds; 0 leaves the policy at its default.
struct QosOptions {
  double deadline_s = 0.0;        ///< writer: offered deadline (a promise to readers)
  double liveliness_lease_s = 0;  ///< writer: MANUAL_BY_TOPIC lease; loss makes the drone leave
  /// writer: dds_write queues the sample in the writer's packet and sends nothing; the caller
  /// sends the packet with dds_write_flush (one datagram for a set of drones' samples).
  bool batch = false;
  /// reader and writer: the endpoint's partition (a publisher or subscriber of its own; Cyclone
  /// takes no partition from a writer's or reader's QoS). Empty: the default partition.
  std::string partition;
};
Entity makeStateEndpoint(dds_entity_t participant, dds_entity_t topic, Role role,
                         const QosOptions& opt = {});
Entity makeTargetEndpoint(dds_entity_t participant, dds_entity_t topic, Role role);
Entity makeCommandEndpoint(dds_entity_t participant, dds_entity_t topic, Role role,
                           const QosOptions& opt = {});
/// keep_all: a recorder that must see every update.
Entity makeStatusEndpoint(dds_entity_t participant, dds_entity_t topic, Role role,
                          bool keep_all = false);
Entity makePlanEndpoint(dds_entity_t participant, dds_entity_t topic, Role role);
Entity makeOperatorEndpoint(dds_entity_t participant, dds_entity_t topic, Role role);
/// DroneHealth: reliable, volatile, keep last 8 per drone and source (an event sample is not
/// replaced by the periodic one after it before a reader at 10 Hz takes it).
/// opt.partition: with security, drone d's health goes in droneStatePartition(d), as its states.
Entity makeHealthEndpoint(dds_entity_t participant, dds_entity_t topic, Role role,
                          const QosOptions& opt = {});
/// ROS 2 cmd_vel (reliable writer: matches reliable and best-effort ROS subscribers) and pose
/// (best-effort reader: matches the reliable and the sensor-data QoS of ROS publishers).
Entity makeRosCmdVelEndpoint(dds_entity_t participant, dds_entity_t topic, Role role);
Entity makeRosPoseEndpoint(dds_entity_t participant, dds_entity_t topic, Role role);

/// DDS Security files of one participant (README "Security"): paths of the identity CA, the
/// identity's certificate and private key, the permissions CA, the signed governance and the
/// identity's signed permissions. All empty: an unsecured participant.
struct SecurityFiles {
  std::string identity;  ///< the identity's name (messages only)
  std::string identity_ca, identity_certificate, private_key;
  std::string permissions_ca, governance, permissions;
  bool enabled() const { return !governance.empty(); }
};
/// With security on, each drone's state is published in a partition of its own (permissions
/// grant by topic and partition, not by key): drone d in "drone<d>". The manager's grant covers
/// "drone*"; it reads each configured drone's partition with a reader of its own.
std::string droneStatePartition(int drone_id);
constexpr const char* kAllDroneStatePartitions = "drone*";

/// A participant with the fleetmpc topics created on it. With security, the topics the identity
/// has no grant for are not created (Cyclone refuses them): their handle holds the error, and an
/// endpoint made on one fails with "Not Allowed By Security".
struct FleetTopics {
  Entity participant;
  Entity state, target, command, status, plan, operator_command, health;
  bool secured = false;
  FleetTopics(int domain_id, const TopicNames& names, const SecurityFiles& security = {});
};

/// Waits until `endpoint` (reader or writer) is matched by at least `count` peers, up to
/// timeout_s; false on timeout or stop.
bool waitForMatch(dds_entity_t endpoint, int count, double timeout_s);

/// SIGINT/SIGTERM set a flag that the loops poll (waits are bounded so they see it soon).
void installStopHandlers();
bool stopRequested();
void requestStop();
/// Clears the flag: a process that runs several loops one after another (tests) starts each
/// with no stop pending.
void clearStopRequest();

/// Copies a state [x, y, z, psi, vx, vy] into a message with those six fields (DroneState,
/// DroneTarget).
template <class Msg>
void setStateFields(Msg& m, const Vec6& x) {
  m.x = x[0];
  m.y = x[1];
  m.z = x[2];
  m.psi = x[3];
  m.vx = x[4];
  m.vy = x[5];
}

/// CLOCK_MONOTONIC in ns: loop deadlines and ages (never jumps).
int64_t monotonicNs();
/// Wall-clock time in ns (dds_time): source timestamps and the fleet clock shared by processes.
inline int64_t wallNs() {
  return dds_time();
}
/// Sleeps until the absolute monotonic time, in slices so that a stop request is seen.
void sleepUntilMonotonic(int64_t deadline_ns);

/// Copies text into a bounded IDL string (char array), truncating.
template <std::size_t N>
void copyText(char (&dst)[N], const std::string& src) {
  const std::size_t n = src.size() < N - 1 ? src.size() : N - 1;
  for (std::size_t i = 0; i < n; ++i) dst[i] = src[i];
  dst[n] = '\0';
}

}  // namespace fleetmpc::service
