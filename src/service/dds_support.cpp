#include "dds_support.hpp"

#include <dlfcn.h>
#include "log_limiter.hpp"

#include <csignal>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <mutex>
#include <stdexcept>

namespace fleetmpc::service {

dds_return_t ddsCheck(dds_return_t rc, const char* what) {
  if (rc < 0) throw std::runtime_error(std::string(what) + ": " + dds_strretcode(rc));
  return rc;
}

Entity& Entity::operator=(Entity&& o) noexcept {
  if (this != &o) {
    if (e_ > 0) dds_delete(e_);
    e_ = o.e_;
    o.e_ = 0;
  }
  return *this;
}

Entity::~Entity() {
  if (e_ > 0) dds_delete(e_);
}

std::string ros2CmdVelTopic(const std::string& ros_prefix, int drone_id) {
  return "rt/" + ros_prefix + std::to_string(drone_id) + "/cmd_vel";
}
std::string ros2PoseTopic(const std::string& ros_prefix, int drone_id) {
  return "rt/" + ros_prefix + std::to_string(drone_id) + "/pose";
}

namespace {

class Qos {
 public:
  Qos() : q_(dds_create_qos()) {}
  ~Qos() { dds_delete_qos(q_); }
  Qos(const Qos&) = delete;
  Qos& operator=(const Qos&) = delete;
  dds_qos_t* get() const { return q_; }

 private:
  dds_qos_t* q_;
};

dds_duration_t seconds(double s) {
  return static_cast<dds_duration_t>(s * 1e9);
}

Entity create(dds_entity_t participant, dds_entity_t topic, Role role, const Qos& qos,
              const char* what, bool batch = false, const std::string& partition = {}) {
  ddsCheck(topic, what);  // a topic a secured participant may not use holds the error
  // A partition is a publisher/subscriber policy: one of its own for this endpoint (deleted with
  // the participant).
  dds_entity_t parent = participant;
  if (!partition.empty()) {
    Qos pq;
    dds_qset_partition1(pq.get(), partition.c_str());
    parent = ddsCheck(role == Role::kReader ? dds_create_subscriber(participant, pq.get(), nullptr)
                                            : dds_create_publisher(participant, pq.get(), nullptr),
                      what);
  }
  // Cyclone 0.10 has no per-writer batching QoS: a writer copies the domain's write-batch flag
  // when it is created, and dds_write_set_batch sets that flag. Set around this one creation.
  if (batch) dds_write_set_batch(true);
  const dds_entity_t e = role == Role::kReader
                             ? dds_create_reader(parent, topic, qos.get(), nullptr)
                             : dds_create_writer(parent, topic, qos.get(), nullptr);
  if (batch) dds_write_set_batch(false);
  ddsCheck(e, what);
  return Entity(e);
}

}  // namespace

Entity makeStateEndpoint(dds_entity_t participant, dds_entity_t topic, Role role,
                         const QosOptions& opt) {
  // Best effort, keep last 1: a late state is worth less than the next one; retransmitting it
  // would only delay the fresher sample behind it.
  Qos q;
  dds_qset_reliability(q.get(), DDS_RELIABILITY_BEST_EFFORT, 0);
  // The reader keeps 8 per drone: a second writer of the same drone id must not hide the first
  // one's samples (the manager takes each; ownership, fleet_manager.cpp).
  dds_qset_history(q.get(), DDS_HISTORY_KEEP_LAST, role == Role::kReader ? 8 : 1);
  dds_qset_durability(q.get(), DDS_DURABILITY_VOLATILE);
  if (role == Role::kWriter) {
    if (opt.deadline_s > 0) dds_qset_deadline(q.get(), seconds(opt.deadline_s));
    // Liveliness asserted by each write: a hung drone bridge loses it after the lease even
    // though its process (and participant) is still there.
    if (opt.liveliness_lease_s > 0) {
      dds_qset_liveliness(q.get(), DDS_LIVELINESS_MANUAL_BY_TOPIC, seconds(opt.liveliness_lease_s));
    }
    // A simulator that stops disposes its drones: the manager sees them leave at once.
    dds_qset_writer_data_lifecycle(q.get(), true);
  }
  return create(participant, topic, role, q, "create state endpoint", opt.batch, opt.partition);
}

Entity makeTargetEndpoint(dds_entity_t participant, dds_entity_t topic, Role role) {
  // Reliable + transient-local: a manager that (re)starts gets every drone's scheduled targets
  // from the live writers. Depth 32: a mission's schedule is published ahead.
  Qos q;
  dds_qset_reliability(q.get(), DDS_RELIABILITY_RELIABLE, seconds(1.0));
  dds_qset_history(q.get(), DDS_HISTORY_KEEP_LAST, 32);
  dds_qset_durability(q.get(), DDS_DURABILITY_TRANSIENT_LOCAL);
  if (role == Role::kWriter) {
    // Cyclone keeps for late joiners what durability_service.history says (default: last 1).
    dds_qset_durability_service(q.get(), 0, DDS_HISTORY_KEEP_LAST, 32, DDS_LENGTH_UNLIMITED,
                                DDS_LENGTH_UNLIMITED, DDS_LENGTH_UNLIMITED);
    // A `fleetmpc target` that exits must not dispose the target it set.
    dds_qset_writer_data_lifecycle(q.get(), false);
  }
  return create(participant, topic, role, q, "create target endpoint");
}

Entity makeOperatorEndpoint(dds_entity_t participant, dds_entity_t topic, Role role) {
  // Reliable, keep all, volatile: an order is for the manager running now, delivered once.
  Qos q;
  dds_qset_reliability(q.get(), DDS_RELIABILITY_RELIABLE, seconds(1.0));
  dds_qset_history(q.get(), DDS_HISTORY_KEEP_ALL, 0);
  dds_qset_durability(q.get(), DDS_DURABILITY_VOLATILE);
  return create(participant, topic, role, q, "create operator endpoint");
}

Entity makeCommandEndpoint(dds_entity_t participant, dds_entity_t topic, Role role,
                           const QosOptions& opt) {
  // Reliable, keep last 1, volatile: every command is delivered unless a newer one replaces it
  // (no queue of stale commands); a restarted drone must not act on an old command.
  Qos q;
  dds_qset_reliability(q.get(), DDS_RELIABILITY_RELIABLE, seconds(0.1));
  dds_qset_history(q.get(), DDS_HISTORY_KEEP_LAST, 1);
  dds_qset_durability(q.get(), DDS_DURABILITY_VOLATILE);
  if (role == Role::kWriter && opt.deadline_s > 0)
    dds_qset_deadline(q.get(), seconds(opt.deadline_s));
  return create(participant, topic, role, q, "create command endpoint", opt.batch);
}

Entity makeStatusEndpoint(dds_entity_t participant, dds_entity_t topic, Role role, bool keep_all) {
  // Reliable with a short history: a recorder sees every update; a status display keeps 1.
  Qos q;
  dds_qset_reliability(q.get(), DDS_RELIABILITY_RELIABLE, seconds(1.0));
  if (keep_all) {
    dds_qset_history(q.get(), DDS_HISTORY_KEEP_ALL, 0);
  } else {
    dds_qset_history(q.get(), DDS_HISTORY_KEEP_LAST, role == Role::kWriter ? 64 : 1);
  }
  dds_qset_durability(q.get(), DDS_DURABILITY_VOLATILE);
  return create(participant, topic, role, q, "create status endpoint");
}

Entity makePlanEndpoint(dds_entity_t participant, dds_entity_t topic, Role role) {
  // Best effort, keep last 1: viewers want the newest plan only.
  Qos q;
  dds_qset_reliability(q.get(), DDS_RELIABILITY_BEST_EFFORT, 0);
  dds_qset_history(q.get(), DDS_HISTORY_KEEP_LAST, 1);
  return create(participant, topic, role, q, "create plan endpoint");
}

Entity makeRosCmdVelEndpoint(dds_entity_t participant, dds_entity_t topic, Role role) {
  Qos q;
  dds_qset_reliability(q.get(), DDS_RELIABILITY_RELIABLE, seconds(0.1));
  dds_qset_history(q.get(), DDS_HISTORY_KEEP_LAST, 1);
  return create(participant, topic, role, q, "create ROS 2 cmd_vel endpoint");
}

Entity makeHealthEndpoint(dds_entity_t participant, dds_entity_t topic, Role role,
                          const QosOptions& opt) {
  Qos q;
  dds_qset_reliability(q.get(), DDS_RELIABILITY_RELIABLE, seconds(0.1));
  dds_qset_history(q.get(), DDS_HISTORY_KEEP_LAST, 8);
  dds_qset_durability(q.get(), DDS_DURABILITY_VOLATILE);
  return create(participant, topic, role, q, "create drone health endpoint", false, opt.partition);
}

Entity makeRosPoseEndpoint(dds_entity_t participant, dds_entity_t topic, Role role) {
  Qos q;
  dds_qset_reliability(
      q.get(), role == Role::kReader ? DDS_RELIABILITY_BEST_EFFORT : DDS_RELIABILITY_RELIABLE,
      seconds(0.1));
  dds_qset_history(q.get(), DDS_HISTORY_KEEP_LAST, 1);
  return create(participant, topic, role, q, "create ROS 2 pose endpoint");
}

namespace {
struct DdsLog {
  std::mutex mutex;
  LogLimiter limiter{5, 1.0, "[dds] "};
};
DdsLog& ddsLog() {
  static DdsLog* log = new DdsLog;  // never destroyed: Cyclone's threads may log at exit
  return *log;
}
void ddsLogSink(void* /*ctx*/, const dds_log_data_t* d) {
  DdsLog& log = ddsLog();
  char code[LogLimiter::kCodeSize];
  std::snprintf(code, sizeof code, "dds_%s:%u", d->function ? d->function : "?", d->line);
  const double now = monotonicNs() * 1e-9;
  std::lock_guard<std::mutex> lock(log.mutex);
  if (!log.limiter.allow(code, -1, now)) return;
  const std::size_t n = d->message ? std::strlen(d->message) : 0;
  std::fwrite(d->message, 1, n, stderr);
  if (n == 0 || d->message[n - 1] != '\n') std::fputc('\n', stderr);
}
}  // namespace

void installDdsLogLimiter() {
  static std::once_flag once;
  std::call_once(once, [] { dds_set_log_sink(&ddsLogSink, nullptr); });
}

void flushDdsLog(double now_s) {
  DdsLog& log = ddsLog();
  std::lock_guard<std::mutex> lock(log.mutex);
  log.limiter.flush(now_s);
}

std::string droneStatePartition(int drone_id) {
  return "drone" + std::to_string(drone_id);
}

namespace {

// The builtin security plugin NAME (dds_security_auth, ...): Debian ships them in a folder of their
// own beside libddsc (.../libddsc0debian/), where Cyclone's loader does not look; by full path
// when found there or beside libddsc, else by name (the loader's search path).
std::string securityPlugin(const char* name) {
  Dl_info info{};
  if (dladdr(reinterpret_cast<void*>(&dds_create_participant), &info) != 0 && info.dli_fname) {
    const std::filesystem::path dir = std::filesystem::path(info.dli_fname).parent_path();
    const std::string file = std::string("lib") + name + ".so";
    for (const auto& p : {dir / "libddsc0debian" / file, dir / file}) {
      std::error_code ec;
      if (std::filesystem::exists(p, ec)) return p.string();
    }
  }
  return name;
}

// The DDS Security properties of a participant (DDS Security 1.1, section 9: builtin plugins).
void setSecurity(dds_qos_t* q, const SecurityFiles& s) {
  const auto prop = [q](const char* name, const std::string& value) {
    dds_qset_prop(q, name, value.c_str());
  };
  const auto file = [](const std::string& path) {
    return "file:" + std::filesystem::absolute(path).string();
  };
  prop("dds.sec.auth.library.path", securityPlugin("dds_security_auth"));
  prop("dds.sec.auth.library.init", "init_authentication");
  prop("dds.sec.auth.library.finalize", "finalize_authentication");
  prop("dds.sec.crypto.library.path", securityPlugin("dds_security_crypto"));
  prop("dds.sec.crypto.library.init", "init_crypto");
  prop("dds.sec.crypto.library.finalize", "finalize_crypto");
  prop("dds.sec.access.library.path", securityPlugin("dds_security_ac"));
  prop("dds.sec.access.library.init", "init_access_control");
  prop("dds.sec.access.library.finalize", "finalize_access_control");
  prop("dds.sec.auth.identity_ca", file(s.identity_ca));
  prop("dds.sec.auth.identity_certificate", file(s.identity_certificate));
  prop("dds.sec.auth.private_key", file(s.private_key));
  prop("dds.sec.access.permissions_ca", file(s.permissions_ca));
  prop("dds.sec.access.governance", file(s.governance));
  prop("dds.sec.access.permissions", file(s.permissions));
}

}  // namespace

FleetTopics::FleetTopics(int domain_id, const TopicNames& names, const SecurityFiles& security)
    : secured(security.enabled()) {
  installDdsLogLimiter();
  Qos q;
  if (secured) setSecurity(q.get(), security);
  const dds_entity_t p = dds_create_participant(static_cast<dds_domainid_t>(domain_id),
                                                secured ? q.get() : nullptr, nullptr);
  ddsCheck(p, ("create participant on domain " + std::to_string(domain_id) +
               (secured ? " with the DDS Security identity " + security.identity +
                              " (its certificate, key, permissions and governance: the log above)"
                        : std::string(" (check CYCLONEDDS_URI)")))
                  .c_str());
  participant = Entity(p);
  auto topic = [&](const dds_topic_descriptor_t* desc, const std::string& name) {
    const dds_entity_t t = dds_create_topic(p, desc, name.c_str(), nullptr, nullptr);
    // No grant for the topic: an endpoint on it reports the error when it is made.
    if (secured && t == DDS_RETCODE_NOT_ALLOWED_BY_SECURITY) return Entity(t);
    ddsCheck(t, ("create topic " + name).c_str());
    return Entity(t);
  };
  state = topic(&fleetmpc_msg_DroneState_desc, names.state());
  target = topic(&fleetmpc_msg_DroneTarget_desc, names.target());
  command = topic(&fleetmpc_msg_VelocityCommand_desc, names.command());
  status = topic(&fleetmpc_msg_FleetStatus_desc, names.status());
  plan = topic(&fleetmpc_msg_PredictedPlan_desc, names.plan());
  operator_command = topic(&fleetmpc_msg_OperatorCommand_desc, names.operatorCommand());
  health = topic(&fleetmpc_msg_DroneHealth_desc, names.health());
}

bool waitForMatch(dds_entity_t endpoint, int count, double timeout_s) {
  const int64_t end = monotonicNs() + static_cast<int64_t>(timeout_s * 1e9);
  while (!stopRequested()) {
    int matched = 0;
    dds_publication_matched_status_t pub;
    dds_subscription_matched_status_t sub;
    if (dds_get_publication_matched_status(endpoint, &pub) == DDS_RETCODE_OK) {
      matched = static_cast<int>(pub.current_count);
    } else if (dds_get_subscription_matched_status(endpoint, &sub) == DDS_RETCODE_OK) {
      matched = static_cast<int>(sub.current_count);
    }
    if (matched >= count) return true;
    if (monotonicNs() >= end) return false;
    dds_sleepfor(DDS_MSECS(10));
  }
  return false;
}

namespace {
std::atomic<bool> g_stop{false};
extern "C" void onStopSignal(int) {
  g_stop.store(true);
}
}  // namespace

void installStopHandlers() {
  struct sigaction sa {};
  sa.sa_handler = onStopSignal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}
bool stopRequested() {
  return g_stop.load();
}
void requestStop() {
  g_stop.store(true);
}
void clearStopRequest() {
  g_stop.store(false);
}

int64_t monotonicNs() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

void sleepUntilMonotonic(int64_t deadline_ns) {
  constexpr int64_t kSlice = 50'000'000;  // stop requests are seen within 50 ms
  while (!stopRequested()) {
    const int64_t now = monotonicNs();
    if (now >= deadline_ns) return;
    const int64_t target = deadline_ns - now > kSlice ? now + kSlice : deadline_ns;
    timespec ts{static_cast<time_t>(target / 1000000000LL),
                static_cast<long>(target % 1000000000LL)};
    clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr);
  }
}

}  // namespace fleetmpc::service
