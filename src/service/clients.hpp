#pragma once
// Client commands: target, mission, status, record.
#include <string>

#include "service_config.hpp"

namespace fleetmpc::service {

/// Where the clients talk: the domain and topic prefix (from a FLEET.yaml or the defaults).
struct Endpoint {
  int domain_id = 0;
  std::string topic_prefix = "fleetmpc/";
};

/// Parses "x,y,z" or "x,y,z,yaw" (finite numbers); throws InputError naming --pos and the text.
Vec6 parsePosition(const std::string& text);

/// Publishes one target (active at once) and waits until a manager acknowledged it. Returns false
/// when no manager matched within wait_s.
bool publishTarget(const Endpoint& ep, int drone_id, const Vec6& target, double wait_s);

/// Asks the manager to remove a silent (stale or lost) drone from the plan: it is down or gone.
/// Waits up to wait_s for the manager's answer (a `removed` or `remove_refused` event for the
/// drone). Returns 0 when removed, 1 when refused (the reason printed) or unanswered.
int requestRemoval(const Endpoint& ep, int drone_id, double wait_s);

/// Publishes the mission's targets scheduled at t0_ns + t on the fleet clock, then keeps the
/// writer alive (transient-local: a manager that restarts gets the schedule) until the last
/// target is past or duration_s (0: that default) ends or a stop is requested.
void runMission(const Endpoint& ep, const Mission& m, int64_t t0_ns, double duration_s, bool quiet);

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
