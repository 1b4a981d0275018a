#include "clients.hpp"

#include <unistd.h>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <map>
#include <sstream>

#include "commands.hpp"
#include "dds_support.hpp"
#include "fleetmpc/fleet/runner.hpp"

namespace fleetmpc::service {
namespace {

TopicNames names(const Endpoint& ep) {
  TopicNames n;
  n.prefix = ep.topic_prefix;
  return n;
}

const char* modeName(uint8_t mode) {
  switch (mode) {
    case fleetmpc_msg_MODE_TRACKING:
      return "tracking";
    case fleetmpc_msg_MODE_HOVER_STALE:
      return "hover-stale";
    case fleetmpc_msg_MODE_HOVER_FAILSAFE:
      return "hover-failsafe";
    case fleetmpc_msg_MODE_LOST:
      return "lost";
    case fleetmpc_msg_MODE_BRAKE:
      return "brake";
    case fleetmpc_msg_MODE_HOLD_DUPLICATE:
      return "hold-duplicate";
    case fleetmpc_msg_MODE_GROUNDED:
      return "grounded";
    default:
      return "unknown";
  }
}

// Target phases of one drone from the recorded updates (the reference changes), with the same
// metrics as `fleetmpc run`, sampled at the updates instead of the 1 ms plant steps.
std::vector<PhaseSummary> phasesFromRows(const std::vector<const TrajectoryRow*>& rows, double dt) {
  constexpr double kSettle = 0.05;
  std::vector<PhaseSummary> out;
  if (rows.empty()) return out;
  std::size_t begin = 0;
  while (begin < rows.size()) {
    std::size_t end = begin + 1;
    while (end < rows.size() && rows[end]->ref == rows[begin]->ref) ++end;
    const Vec3 target = rows[begin]->ref.head<3>();
    const Vec3 start = rows[begin]->state.head<3>();
    // The initial "keep position" phase is not a step (as in `run`).
    if (!(begin == 0 && (target - start).norm() < 1e-6)) {
      PhaseSummary p;
      p.t = rows[begin]->t;
      p.target = rows[begin]->ref;
      double last_violation = -1.0;
      const Vec3 step = target - start;
      for (std::size_t k = begin; k < end; ++k) {
        const Vec3 pos = rows[k]->state.head<3>();
        const double err = (pos - target).norm();
        if (err >= kSettle) last_violation = rows[k]->t;
        if (step.norm() > 1e-6)
          p.overshoot_m = std::max(p.overshoot_m, (pos - target).dot(step.normalized()));
        p.final_err_m = err;
      }
      if (p.final_err_m < kSettle)
        p.settle_s = last_violation < 0 ? 0.0 : last_violation + dt - p.t;
      out.push_back(p);
    }
    begin = end;
  }
  return out;
}

}  // namespace

Vec6 parsePosition(const std::string& text) {
  std::vector<double> v;
  std::stringstream ss(text);
  std::string item;
  bool ok = true;
  while (std::getline(ss, item, ',')) {
    char* end = nullptr;
    const double x = std::strtod(item.c_str(), &end);
    if (item.empty() || end == item.c_str() || *end != '\0' || !std::isfinite(x)) ok = false;
    v.push_back(x);
  }
  if (!text.empty() && text.back() == ',') ok = false;
  if (!ok || (v.size() != 3 && v.size() != 4)) {
    throw InputError(
        "--pos: expected x,y,z or x,y,z,yaw (finite numbers, metres and radians), got '" + text +
        "'");
  }
  Vec6 s = Vec6::Zero();
  for (std::size_t i = 0; i < v.size(); ++i) s[static_cast<int>(i)] = v[i];
  return s;
}

uint64_t nextTargetSeq() {
  static std::atomic<uint64_t> last{0};
  const auto now = static_cast<uint64_t>(wallNs());
  uint64_t prev = last.load();
  uint64_t next = 0;
  do {
    next = std::max(now, prev + 1);
  } while (!last.compare_exchange_weak(prev, next));
  return next;
}

namespace {

// The FleetStatus reader a client creates before it writes targets (status is volatile: a reader
// created later would miss the update that carries the ack), and the matching of the acks.
class AckReader {
 public:
  explicit AckReader(const FleetTopics& dds)
      : reader_(makeStatusEndpoint(dds.participant, dds.status, Role::kReader, true)),
        secured_(dds.secured) {}
  /// Waits until a status writer (a fleet manager) matched, up to the monotonic deadline.
  /// Secured, until its first status arrived: DDS Security matches each endpoint pair on its own
  /// after a key exchange, so this reader may know the manager's status writer before that writer
  /// knows this reader, and an ack in a status sent meanwhile would be lost.
  void waitForManager(int64_t deadline_ns) {
    while (!stopRequested() && monotonicNs() < deadline_ns) {
      if (waitForMatch(reader_, 1, 0.0) && (!secured_ || statusArrived())) return;
      dds_sleepfor(DDS_MSECS(10));
    }
  }
  /// Takes the statuses that arrived and records the acks of `c`. True when all are answered.
  bool poll(std::vector<TargetConfirmation>& c) {
    for (;;) {
      void* samples[16] = {nullptr};
      dds_sample_info_t infos[16];
      const int n = dds_take(reader_, samples, infos, 16, 16);
      if (n <= 0) break;
      for (int i = 0; i < n; ++i) {
        if (!infos[i].valid_data) continue;
        const auto& st = *static_cast<const fleetmpc_msg_FleetStatus*>(samples[i]);
        for (uint32_t k = 0; k < st.target_acks._length; ++k) {
          const fleetmpc_msg_TargetAck& a = st.target_acks._buffer[k];
          for (TargetConfirmation& t : c) {
            if (t.answered || t.drone_id != a.drone_id || t.seq != a.seq) continue;
            t.answered = true;
            t.accepted = a.accepted;
            t.code = a.code;
            t.text = a.text;
          }
        }
      }
      dds_return_loan(reader_, samples, n);
      if (n < 16) break;
    }
    return std::all_of(c.begin(), c.end(), [](const auto& t) { return t.answered; });
  }
  /// Takes the statuses that arrived (before any target is written: no ack in them); true if any.
  bool statusArrived() {
    void* samples[16] = {nullptr};
    dds_sample_info_t infos[16];
    const int n = dds_take(reader_, samples, infos, 16, 16);
    if (n > 0) dds_return_loan(reader_, samples, n);
    return n > 0;
  }
  /// Polls until every sample is answered, the monotonic deadline passed or a stop is requested.
  bool waitAll(std::vector<TargetConfirmation>& c, int64_t deadline_ns) {
    for (;;) {
      if (poll(c)) return true;
      if (stopRequested() || monotonicNs() >= deadline_ns) return false;
      dds_sleepfor(DDS_MSECS(10));
    }
  }

 private:
  Entity reader_;
  bool secured_ = false;
};

int64_t deadlineIn(double s) {
  return monotonicNs() + static_cast<int64_t>(s * 1e9);
}

}  // namespace

int reportConfirmations(const char* who, const std::vector<TargetConfirmation>& c,
                        double timeout_s) {
  int code = 0;
  for (const TargetConfirmation& t : c) {
    if (t.answered && t.accepted) continue;
    code = 1;
    if (t.answered) {
      std::fprintf(stderr, "%s: target seq %llu for drone %u rejected: %s: %s\n", who,
                   static_cast<unsigned long long>(t.seq), t.drone_id, t.code.c_str(),
                   t.text.c_str());
    } else {
      std::fprintf(stderr,
                   "%s: no fleet manager confirmed target seq %llu for drone %u within %.1f s\n",
                   who, static_cast<unsigned long long>(t.seq), t.drone_id, timeout_s);
    }
  }
  return code;
}

bool publishTarget(const Endpoint& ep, int drone_id, const Vec6& target, double wait_s,
                   double confirm_s, TargetConfirmation* confirmation) {
  FleetTopics dds(ep.domain_id, names(ep), ep.security);
  AckReader acks(dds);
  Entity writer = makeTargetEndpoint(dds.participant, dds.target, Role::kWriter);
  if (!waitForMatch(writer, 1, wait_s)) return false;
  const int64_t deadline = deadlineIn(confirm_s);
  acks.waitForManager(deadline);
  fleetmpc_msg_DroneTarget t{};
  t.drone_id = static_cast<uint32_t>(drone_id);
  t.seq = nextTargetSeq();
  t.stamp_ns = wallNs();
  t.start_ns = 0;  // at once
  setStateFields(t, target);
  std::vector<TargetConfirmation> c(1);
  c[0].drone_id = t.drone_id;
  c[0].seq = t.seq;
  ddsCheck(dds_write(writer, &t), "write target");
  acks.waitAll(c, deadline);
  *confirmation = c[0];
  return true;
}

int requestRemoval(const Endpoint& ep, int drone_id, double wait_s) {
  FleetTopics dds(ep.domain_id, names(ep), ep.security);
  // The status reader before the order: FleetStatus is volatile, the answer comes in the next one.
  Entity status = makeStatusEndpoint(dds.participant, dds.status, Role::kReader, true);
  Entity writer = makeOperatorEndpoint(dds.participant, dds.operator_command, Role::kWriter);
  const int64_t end = monotonicNs() + static_cast<int64_t>(wait_s * 1e9);
  if (!waitForMatch(writer, 1, wait_s) || !waitForMatch(status, 1, wait_s)) {
    std::fprintf(stderr, "fleetmpc remove: no fleet manager on domain %d within %.1f s\n",
                 ep.domain_id, wait_s);
    return 1;
  }
  // Secured: until the manager's status writer knows this reader too (AckReader::waitForManager).
  for (bool got = !dds.secured; !got && monotonicNs() < end && !stopRequested();) {
    void* samples[8] = {nullptr};
    dds_sample_info_t infos[8];
    const int n = dds_take(status, samples, infos, 8, 8);
    if (n > 0) dds_return_loan(status, samples, n);
    got = n > 0;
    if (!got) dds_sleepfor(DDS_MSECS(10));
  }
  fleetmpc_msg_OperatorCommand c{};
  c.drone_id = static_cast<uint32_t>(drone_id);
  c.seq = static_cast<uint64_t>(wallNs());
  c.stamp_ns = wallNs();
  c.action = fleetmpc_msg_OPERATOR_REMOVE;
  ddsCheck(dds_write(writer, &c), "write operator command");
  while (monotonicNs() < end && !stopRequested()) {
    void* samples[8] = {nullptr};
    dds_sample_info_t infos[8];
    const int n = dds_take(status, samples, infos, 8, 8);
    int verdict = -1;
    for (int i = 0; i < n && verdict < 0; ++i) {
      if (!infos[i].valid_data) continue;
      const auto& st = *static_cast<const fleetmpc_msg_FleetStatus*>(samples[i]);
      for (uint32_t k = 0; k < st.events._length; ++k) {
        const fleetmpc_msg_StatusEvent& e = st.events._buffer[k];
        if (e.drone_id != drone_id) continue;
        const std::string code = e.code;
        if (code == "removed") {
          std::printf("drone %d removed: %s\n", drone_id, e.text);
          verdict = 0;
        } else if (code == "remove_refused") {
          std::fprintf(stderr, "fleetmpc remove: drone %d: refused: %s\n", drone_id, e.text);
          verdict = 1;
        }
      }
    }
    if (n > 0) dds_return_loan(status, samples, n);
    if (verdict >= 0) return verdict;
    dds_sleepfor(DDS_MSECS(20));
  }
  std::fprintf(stderr, "fleetmpc remove: no answer from the fleet manager within %.1f s\n", wait_s);
  return 1;
}

std::vector<TargetConfirmation> runMission(const Endpoint& ep, const Mission& m, int64_t t0_ns,
                                           double duration_s, bool quiet, double confirm_s) {
  FleetTopics dds(ep.domain_id, names(ep), ep.security);
  AckReader acks(dds);
  Entity writer = makeTargetEndpoint(dds.participant, dds.target, Role::kWriter);
  // A manager's status must reach this reader before its ack goes out (discovery, bounded).
  acks.waitForManager(deadlineIn(confirm_s));
  double last_t = 0.0;
  std::vector<TargetConfirmation> confirmations;
  // Interleave by time so that every drone's schedule is in order on the wire.
  std::vector<std::pair<double, std::pair<int, Vec6>>> all;
  for (const MissionDrone& d : m.drones) {
    for (const MissionStep& s : d.steps) all.push_back({s.t, {d.id, s.state}});
  }
  std::stable_sort(all.begin(), all.end(),
                   [](const auto& a, const auto& b) { return a.first < b.first; });
  for (const auto& [t, item] : all) {
    const auto& [id, x] = item;
    fleetmpc_msg_DroneTarget msg{};
    msg.drone_id = static_cast<uint32_t>(id);
    msg.seq = nextTargetSeq();
    msg.stamp_ns = wallNs();
    msg.start_ns = t0_ns + std::llround(t * 1e9);
    setStateFields(msg, x);
    ddsCheck(dds_write(writer, &msg), "write target");
    TargetConfirmation c;
    c.drone_id = msg.drone_id;
    c.seq = msg.seq;
    confirmations.push_back(c);
    last_t = std::max(last_t, t);
  }
  const int64_t confirm_deadline = deadlineIn(confirm_s);
  if (!quiet) {
    std::fprintf(stderr, "[mission] %s: %zu targets for %zu drones published, t0 = %.3f s\n",
                 m.name.c_str(), all.size(), m.drones.size(), t0_ns * 1e-9);
  }
  // Keep the durable writer alive while the schedule runs (on the wall clock), reading the acks.
  const int64_t now_wall = wallNs();
  const double remaining = (t0_ns - now_wall) * 1e-9 + last_t + 1.0;
  const double stay = duration_s > 0 ? duration_s : std::max(1.0, remaining);
  const int64_t stay_end = deadlineIn(stay);
  while (!stopRequested() && monotonicNs() < stay_end) {
    acks.poll(confirmations);
    sleepUntilMonotonic(std::min(stay_end, monotonicNs() + 20'000'000));
  }
  acks.waitAll(confirmations, confirm_deadline);
  return confirmations;
}

namespace {

// The events of the bridges' and mocap's DroneHealth samples (link lost, watchdog, pose lost, ...),
// which the manager does not relay: kept until the next status print. The reader keeps 8 samples
// a drone and source (0.8 s at 10 Hz): taken every 50 ms at most.
class HealthEvents {
 public:
  explicit HealthEvents(const FleetTopics& dds) {
    // Secured, the drones' health is in their partitions (a viewer's grant: drone*); a grant
    // without the health topic leaves no topic.
    QosOptions all;
    if (dds.secured) all.partition = kAllDroneStatePartitions;
    if (dds.health.get() > 0)
      reader_ = makeHealthEndpoint(dds.participant, dds.health, Role::kReader, all);
  }
  void take() {
    if (reader_.get() <= 0) return;
    void* samples[8] = {nullptr};
    dds_sample_info_t infos[8];
    for (int n; (n = dds_take(reader_, samples, infos, 8, 8)) > 0;) {
      for (int i = 0; i < n; ++i) {
        if (!infos[i].valid_data) continue;
        const auto& h = *static_cast<const fleetmpc_msg_DroneHealth*>(samples[i]);
        const char* src = h.source == fleetmpc_msg_HEALTH_SOURCE_MOCAP ? "mocap" : "bridge";
        for (uint32_t k = 0; k < h.events._length; ++k) {
          char line[192];
          std::snprintf(line, sizeof line, "  event %s/%s (drone %u): %s\n", src,
                        h.events._buffer[k].code, h.drone_id, h.events._buffer[k].text);
          if (lines_.size() < kMaxLines) {
            lines_.emplace_back(line);
          } else {
            ++dropped_;
          }
        }
      }
      dds_return_loan(reader_, samples, n);
      if (n < 8) break;
    }
  }
  void print() {
    for (const std::string& l : lines_) std::fputs(l.c_str(), stdout);
    if (dropped_ > 0) std::printf("  %ld more bridge/mocap events dropped\n", dropped_);
    lines_.clear();
    dropped_ = 0;
  }

 private:
  static constexpr std::size_t kMaxLines = 64;
  Entity reader_;
  std::vector<std::string> lines_;
  long dropped_ = 0;
};

}  // namespace

namespace {

void appendf(std::string* out, const char* fmt, ...) __attribute__((format(printf, 2, 3)));
void appendf(std::string* out, const char* fmt, ...) {
  char line[512];
  va_list ap;
  va_start(ap, fmt);
  std::vsnprintf(line, sizeof line, fmt, ap);
  va_end(ap);
  *out += line;
}

// The manager's statuses between two refreshes: the newest one shown, the events of every one
// (an event is in one status only: a display that kept only the newest lost the others').
class StatusView {
 public:
  explicit StatusView(const FleetTopics& dds)
      : reader_(makeStatusEndpoint(dds.participant, dds.status, Role::kReader, true)) {}
  /// Takes every status that arrived; true if any.
  bool take() {
    bool got = false;
    void* samples[8] = {nullptr};
    dds_sample_info_t infos[8];
    for (int n; (n = dds_take(reader_, samples, infos, 8, 8)) > 0;) {
      for (int i = 0; i < n; ++i) {
        if (!infos[i].valid_data) continue;
        got = true;
        format(*static_cast<const fleetmpc_msg_FleetStatus*>(samples[i]));
      }
      dds_return_loan(reader_, samples, n);
      if (n < 8) break;
    }
    has_ = has_ || got;
    fresh_ = fresh_ || got;
    return got;
  }
  bool has() const { return has_; }
  /// A status arrived since the last print (none: the manager is silent, nothing is reprinted).
  bool fresh() const { return fresh_; }
  void print() {
    fresh_ = false;
    std::fputs(newest_.c_str(), stdout);
    for (const std::string& e : events_) std::fputs(e.c_str(), stdout);
    if (dropped_ > 0) std::printf("  %ld more manager events dropped\n", dropped_);
    events_.clear();
    dropped_ = 0;
  }

 private:
  void format(const fleetmpc_msg_FleetStatus& st) {
    newest_.clear();
    appendf(&newest_,
            "fleet manager %u: update %llu, t %.2f s, solve %.0f us (%s, %u Newton iterations), "
            "residual %.2e, deadline misses %llu, %u drones\n",
            st.manager_id, static_cast<unsigned long long>(st.updates), st.t, st.solve_us,
            st.solve_status, st.solve_iterations, st.residual,
            static_cast<unsigned long long>(st.deadline_misses), st.drones._length);
    for (uint32_t i = 0; i < st.drones._length; ++i) {
      const auto& d = st.drones._buffer[i];
      appendf(&newest_,
              "  drone %3u %-14s pos (%6.2f, %6.2f, %6.2f) psi %5.2f  ref (%6.2f, %6.2f, %6.2f) "
              "u (%5.2f, %5.2f, %5.2f, %5.2f)  age %.3f s  rejected %u  old %u  gaps %u\n",
              d.drone_id, modeName(d.mode), d.state[0], d.state[1], d.state[2], d.state[3],
              d.ref[0], d.ref[1], d.ref[2], d.command[0], d.command[1], d.command[2], d.command[3],
              d.state_age_s, d.rejected_samples, d.discarded_old_seq, d.seq_gaps);
    }
    for (uint32_t i = 0; i < st.events._length; ++i) {
      const auto& e = st.events._buffer[i];
      if (events_.size() == kMaxEvents) {
        ++dropped_;
        continue;
      }
      std::string line;
      appendf(&line, "  event %s (drone %lld): %s\n", e.code, static_cast<long long>(e.drone_id),
              e.text);
      events_.push_back(line);
    }
  }
  static constexpr std::size_t kMaxEvents = 256;
  Entity reader_;
  bool has_ = false, fresh_ = false;
  std::string newest_;
  std::vector<std::string> events_;
  long dropped_ = 0;
};

}  // namespace

bool runStatus(const Endpoint& ep, double refresh_s, double duration_s, bool once, double wait_s) {
  FleetTopics dds(ep.domain_id, names(ep), ep.security);
  StatusView status(dds);
  HealthEvents health(dds);
  const int64_t start = monotonicNs();
  const int64_t end = duration_s > 0 ? start + static_cast<int64_t>(duration_s * 1e9) : INT64_MAX;
  const int64_t first_deadline = start + static_cast<int64_t>(wait_s * 1e9);
  const bool tty = !once && isatty(fileno(stdout));
  while (!stopRequested() && monotonicNs() < end) {
    status.take();
    if (status.fresh()) {
      if (tty) std::printf("\033[H\033[2J");
      health.take();
      status.print();
      health.print();
      std::fflush(stdout);
      if (once) return true;
    }
    if (once && monotonicNs() > first_deadline) return false;
    // Between refreshes both readers are drained every 50 ms (each keeps a bounded history).
    const int64_t next =
        monotonicNs() + static_cast<int64_t>((status.has() ? refresh_s : 0.02) * 1e9);
    for (int64_t now = monotonicNs(); now < next && !stopRequested(); now = monotonicNs()) {
      health.take();
      status.take();
      sleepUntilMonotonic(std::min(next, now + 50'000'000));
    }
  }
  return status.has();
}

long runRecord(const Endpoint& ep, const RecordOptions& opt) {
  FleetTopics dds(ep.domain_id, names(ep), ep.security);
  Entity reader = makeStatusEndpoint(dds.participant, dds.status, Role::kReader, true);
  Entity waitset(ddsCheck(dds_create_waitset(dds.participant), "create waitset"));
  const dds_entity_t rc =
      ddsCheck(dds_create_readcondition(reader, DDS_ANY_STATE), "read condition");
  ddsCheck(dds_waitset_attach(waitset, rc, reader), "waitset attach");
  RunResult r;
  r.scenario = opt.name;
  std::map<int, std::size_t> drone_index;
  const int64_t start = monotonicNs();
  const int64_t end =
      opt.duration_s > 0 ? start + static_cast<int64_t>(opt.duration_s * 1e9) : INT64_MAX;
  int64_t last_status = 0;
  long updates = 0;
  double first_t = 0.0;
  std::vector<double> times;
  while (!stopRequested() && monotonicNs() < end && (opt.updates <= 0 || updates < opt.updates)) {
    if (opt.idle_s > 0 && updates > 0 && monotonicNs() - last_status > opt.idle_s * 1e9) break;
    dds_attach_t triggered[1];
    dds_waitset_wait(waitset, triggered, 1, DDS_MSECS(50));
    void* samples[64] = {nullptr};
    dds_sample_info_t infos[64];
    const int n = dds_take(reader, samples, infos, 64, 64);
    for (int i = 0; i < n && (opt.updates <= 0 || updates < opt.updates); ++i) {
      if (!infos[i].valid_data) continue;
      const auto& st = *static_cast<const fleetmpc_msg_FleetStatus*>(samples[i]);
      if (st.drones._length == 0) continue;  // no drone yet: nothing was controlled
      if (updates == 0) first_t = st.t;
      ++updates;
      last_status = monotonicNs();
      const double t = st.t - first_t;
      times.push_back(t);
      r.solve_us.push_back(st.solve_us);
      r.residual.push_back(st.residual);
      ++r.status_counts[st.solve_status];
      for (uint32_t k = 0; k < st.drones._length; ++k) {
        const auto& d = st.drones._buffer[k];
        TrajectoryRow row;
        row.t = t;
        row.drone = static_cast<int>(d.drone_id);
        for (int j = 0; j < 6; ++j) row.state[j] = d.state[j];
        for (int j = 0; j < 4; ++j) {
          row.u[j] = d.command[j];
          row.ref[j] = d.ref[j];
        }
        row.solve_us = st.solve_us;
        row.residual = st.residual;
        r.rows.push_back(row);
        if (!drone_index.count(row.drone)) {
          drone_index[row.drone] = r.drones.size();
          DroneSummary ds;
          ds.id = row.drone;
          r.drones.push_back(ds);
        }
        DroneSummary& ds = r.drones[drone_index[row.drone]];
        ds.max_abs_u = std::max(ds.max_abs_u, row.u.cwiseAbs().maxCoeff());
      }
    }
    if (n > 0) dds_return_loan(reader, samples, n);
  }
  r.updates = static_cast<int>(updates);
  if (times.size() >= 2) {
    std::vector<double> steps;
    for (std::size_t k = 1; k < times.size(); ++k) steps.push_back(times[k] - times[k - 1]);
    r.dt = percentiles(steps).median;
  }
  for (DroneSummary& ds : r.drones) {
    std::vector<const TrajectoryRow*> mine;
    for (const TrajectoryRow& row : r.rows) {
      if (row.drone == ds.id) mine.push_back(&row);
    }
    ds.phases = phasesFromRows(mine, r.dt);
  }
  writeRunOutputs(r, opt.out_dir);
  return updates;
}

}  // namespace fleetmpc::service
