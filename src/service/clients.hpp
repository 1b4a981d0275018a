#pragma once
// Client commands: target, mission, status, record.
#include <cstdint>
#include <string>
#include <vector>

#include "service_config.hpp"

namespace fleetmpc::service {

/// Where the clients talk: the domain and topic prefix (from a FLEET.yaml or the defaults), and
/// the DDS Security identity (service.security; none: unsecured).
struct Endpoint {
  int domain_id = 0;
  std::string topic_prefix = "fleetmpc/";
  SecurityFiles security;
};

/// Parses "x,y,z" or "x,y,z,yaw" (finite numbers); throws InputError naming --pos and the text.
Vec6 parsePosition(const std::string& text);

/// One target sample a client wrote and the fleet manager's answer to it (FleetStatus
/// target_acks, matched by drone id and sequence number).
struct TargetConfirmation {
  uint32_t drone_id = 0;
  uint64_t seq = 0;
  bool answered = false, accepted = false;
  std::string code, text;
};

/// Sequence numbers of the target samples of this process: the wall clock in ns, strictly
/// increasing within the process, so that acks of another client's samples never match.
uint64_t nextTargetSeq();

/// Prints every rejection (with its reason) and every sample no manager answered within
/// timeout_s ("no fleet manager confirmed target seq N for drone D within S s") on stderr.
/// Returns 0 when every sample was accepted, 1 otherwise.
int reportConfirmations(const char* who, const std::vector<TargetConfirmation>& c,
                        double timeout_s);

/// Publishes one target (active at once) once a target reader matched (up to wait_s; false when
/// none did), then waits up to confirm_s for the manager's ack of it (*confirmation).
bool publishTarget(const Endpoint& ep, int drone_id, const Vec6& target, double wait_s,
                   double confirm_s, TargetConfirmation* confirmation);

/// Asks the manager to remove a silent (stale or lost) drone from the plan: it is down or gone.
/// Waits up to wait_s for the manager's answer (a `removed` or `remove_refused` event for the
/// drone). Returns 0 when removed, 1 when refused (the reason printed) or unanswered.
int requestRemoval(const Endpoint& ep, int drone_id, double wait_s);

/// Publishes the mission's targets scheduled at t0_ns + t on the fleet clock, then keeps the
/// writer alive (transient-local: a manager that restarts gets the schedule) until the last
/// target is past or duration_s (0: that default) ends or a stop is requested, and at least until
/// every sample was answered or confirm_s passed since the publication. Returns the answers.
std::vector<TargetConfirmation> runMission(const Endpoint& ep, const Mission& m, int64_t t0_ns,
                                           double duration_s, bool quiet, double confirm_s);

/// Prints the fleet status, a line per drone, every refresh_s; once: the first status only.
/// Returns false when `once` and no status arrived within wait_s.
bool runStatus(const Endpoint& ep, double refresh_s, double duration_s, bool once, double wait_s);

struct RecordOptions {
  std::string out_dir;
  std::string name = "dds";
  double duration_s = 0.0;  ///< wall seconds; 0: until stopped
  long updates = 0;         ///< stop after this many fleet updates; 0: no limit
  double idle_s = 0.0;      ///< stop this long after the last status once one arrived; 0: never
};
/// Records FleetStatus into trajectory.csv and summary.json (the `fleetmpc run` format).
/// Returns the number of updates recorded.
long runRecord(const Endpoint& ep, const RecordOptions& opt);

}  // namespace fleetmpc::service
