#include "drone_simulator.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>

#include "dds_support.hpp"
#include "fleetmpc/fleet/plant.hpp"

namespace fleetmpc::service {
namespace {

constexpr int kSeqRing = 1024;                // publication times kept for the latency measurement
constexpr int64_t kLogFlushNs = 100'000'000;  // truth and command logs: a kill loses <= 0.1 s

// An optional CSV file (truth, command log): buffered, flushed by the caller, closed at the end.
class CsvLog {
 public:
  CsvLog(const std::string& path, const char* header) {
    if (path.empty()) return;
    f_ = std::fopen(path.c_str(), "w");
    if (!f_) throw std::runtime_error("sim: cannot open " + path + " for writing");
    std::setvbuf(f_, nullptr, _IOFBF, 1 << 16);
    std::fprintf(f_, "%s\n", header);
  }
  CsvLog(const CsvLog&) = delete;
  CsvLog& operator=(const CsvLog&) = delete;
  ~CsvLog() {
    if (f_) std::fclose(f_);
  }
  std::FILE* get() const { return f_; }
  void flush() {
    if (f_) std::fflush(f_);
  }

 private:
  std::FILE* f_ = nullptr;
};

struct SimDrone {
  SimDrone(int drone_id, const SimulatedDrone& p) : id(drone_id), plant(p) {}
  int id = 0;
  SimulatedDrone plant;
  Vec4 command = Vec4::Zero();
  bool hover_commanded = true;     // the last command's mode was not tracking
  int64_t command_ns = INT64_MIN;  // monotonic receipt; INT64_MIN: none yet
  int64_t sim_ns = 0;              // monotonic time the plant has been integrated to
  bool hovering = true;
  uint64_t seq = 0;
  uint64_t awaited_seq = 0;      // lock-step: the first state of this step; its command or a later
                                 // one (for a resend) ends the step
  Vec6 measured = Vec6::Zero();  // lock-step: this step's measurement, resent unchanged
  bool got_command = false;
  dds_entity_t writer = 0;       // its state writer (one for all drones unless secured)
  std::vector<Vec6> delay_line;  // measurement latency: states of past ticks
  int delay_head = 0;
  std::array<int64_t, kSeqRing> published_ns{};
  std::array<int64_t, kSeqRing> published_stamp{};  // the states' source timestamps
};

class DroneSimulator {
 public:
  DroneSimulator(const FleetConfig& c, const SimulatorOptions& o)
      : cfg_(c),
        opt_(o),
        dds_(c.service.domain_id, names(c), resolveSecurity(c.service, defaultIdentity(c))),
        noise_(c.scenario.plant.noise_std, c.scenario.plant.seed),
        truth_(o.truth_path, "mono_ns,drone,x,y,z,psi,vx,vy,hovering"),
        command_log_(o.command_log_path,
                     "mono_ns,drone,mode,state_seq,state_age_s,computed_age_s,applied") {
    const PlantSettings& pl = cfg_.scenario.plant;
    const int delay_ticks =
        static_cast<int>(std::lround(cfg_.service.sim_latency * cfg_.service.state_rate));
    for (const DroneSpec& d : cfg_.scenario.drones) {
      if (!opt_.drones.empty() &&
          std::find(opt_.drones.begin(), opt_.drones.end(), d.id) == opt_.drones.end()) {
        continue;
      }
      SimDrone s(d.id, SimulatedDrone(pl.has_model ? pl.model : d.model.velocity(), pl.lag_z,
                                      pl.lag_psi, d.initial_state));
      s.delay_line.assign(static_cast<std::size_t>(delay_ticks) + 1, d.initial_state);
      drones_.push_back(std::move(s));
    }
    QosOptions state_qos;
    state_qos.liveliness_lease_s = cfg_.service.liveliness_lease;
    state_qos.deadline_s = 2.0 / cfg_.service.state_rate;  // offered: a state every other period
    // One datagram per tick for all simulated drones (dds_write_flush after the set): one wake-up
    // of the manager's receive thread instead of one per drone.
    state_qos.batch = true;
    // Secured: each drone's states in its partition (README "Security"), a writer per drone (and
    // a datagram per drone and tick: each writer flushes its own).
    for (SimDrone& d : drones_) {
      if (state_writers_.empty() || dds_.secured) {
        if (dds_.secured) state_qos.partition = droneStatePartition(d.id);
        state_writers_.push_back(
            makeStateEndpoint(dds_.participant, dds_.state, Role::kWriter, state_qos));
      }
      d.writer = state_writers_.back();
    }
    command_reader_ = makeCommandEndpoint(dds_.participant, dds_.command, Role::kReader);
    waitset_ = Entity(ddsCheck(dds_create_waitset(dds_.participant), "create waitset"));
    const dds_entity_t rc =
        ddsCheck(dds_create_readcondition(command_reader_, DDS_ANY_STATE), "read condition");
    ddsCheck(dds_waitset_attach(waitset_, rc, command_reader_), "waitset attach");
    report_.latency_us.reserve(1 << 18);
  }

  SimulatorReport run() { return opt_.lockstep ? runLockstep() : runRealtime(); }

 private:
  static TopicNames names(const FleetConfig& c) {
    TopicNames n;
    n.prefix = c.service.topic_prefix;
    return n;
  }
  // The drone's own identity when the simulator serves one drone; `sim` (granted every drone's
  // state partition, tools/make-certs.sh) when it serves several.
  static std::string defaultIdentity(const FleetConfig& c) {
    const auto& ds = c.scenario.drones;
    return ds.size() == 1 ? "drone-" + std::to_string(ds.front().id) : "sim";
  }
  void flushStates() {
    for (const Entity& w : state_writers_) dds_write_flush(w);
  }
  // Integrates one drone to monotonic time t, hovering when the watchdog has expired.
  void advanceTo(SimDrone& d, int64_t t);
  // advanceTo, and with a truth log a row at every state period of a gap longer than one (the
  // process was stopped or starved): the log has the plant's path, not a jump.
  void advanceLogged(SimDrone& d, int64_t t);
  void takeCommands(int64_t now);
  /// Commands come from one manager writer: the first one heard, until it has been silent for
  /// the watchdog time (the drones hover by themselves then; a restarted manager takes over).
  /// Another writer meanwhile is a rogue: its commands are ignored, counted and reported.
  bool fromManager(uint64_t writer, int64_t now);
  void publish(SimDrone& d, const Vec6& measured, int64_t stamp, int64_t now);
  void logTruth(const SimDrone& d, int64_t t);
  void logCommand(const SimDrone& d, const fleetmpc_msg_VelocityCommand& c, int64_t now,
                  bool applied);
  void flushLogs(int64_t now);
  SimulatorReport runRealtime();
  SimulatorReport runLockstep();

  FleetConfig cfg_;
  SimulatorOptions opt_;
  FleetTopics dds_;
  StateNoise noise_;
  CsvLog truth_, command_log_;
  int64_t logs_flushed_ns_ = 0;
  std::vector<SimDrone> drones_;
  std::vector<Entity> state_writers_;
  Entity command_reader_, waitset_;
  SimulatorReport report_;
  bool has_manager_ = false;
  uint64_t manager_ = 0;
  int64_t manager_heard_ns_ = 0, rogue_reported_ns_ = INT64_MIN / 2;
};

void DroneSimulator::advanceTo(SimDrone& d, int64_t t) {
  const auto step_ns = static_cast<int64_t>(cfg_.scenario.plant.step * 1e9);
  const auto watchdog_ns = static_cast<int64_t>(cfg_.service.watchdog * 1e9);
  while (d.sim_ns < t) {
    const int64_t h = std::min(step_ns, t - d.sim_ns);
    // The AR.Drone hovers by itself when commands stop, and when told to (every mode but
    // tracking): it brakes actively (FailsafeSettings::hover_time_constant), as the real one does.
    const bool timed_out = d.command_ns == INT64_MIN || d.sim_ns - d.command_ns > watchdog_ns;
    if (timed_out && !d.hovering) ++report_.watchdog_hovers;
    d.hovering = timed_out;
    if (timed_out || d.hover_commanded) {
      d.plant.stepHover(cfg_.scenario.failsafe.hover_time_constant, h * 1e-9);
    } else {
      d.plant.step(d.command, h * 1e-9);
    }
    d.sim_ns += h;
  }
}

void DroneSimulator::advanceLogged(SimDrone& d, int64_t t) {
  if (truth_.get()) {
    const auto period = static_cast<int64_t>(1e9 / cfg_.service.state_rate);
    while (t - d.sim_ns > period) {
      advanceTo(d, d.sim_ns + period);
      logTruth(d, d.sim_ns);
    }
  }
  advanceTo(d, t);
}

void DroneSimulator::takeCommands(int64_t now) {
  constexpr int kBatch = 64;
  void* samples[kBatch] = {nullptr};
  dds_sample_info_t infos[kBatch];
  for (;;) {
    const int n = dds_take(command_reader_, samples, infos, kBatch, kBatch);
    if (n <= 0) break;
    for (int i = 0; i < n; ++i) {
      if (!infos[i].valid_data) continue;
      const auto& c = *static_cast<const fleetmpc_msg_VelocityCommand*>(samples[i]);
      if (!fromManager(infos[i].publication_handle, now)) continue;
      for (SimDrone& d : drones_) {
        if (d.id != static_cast<int>(c.drone_id)) continue;
        // A command that waited longer than the watchdog (this process was stopped, or the link
        // queued it) is not flown: by then the drone hovers by itself, and the command is from a
        // state it left long ago. Its age is its source timestamp's (shared clock).
        const auto watchdog_ns = static_cast<int64_t>(cfg_.service.watchdog * 1e9);
        const bool too_old =
            !opt_.lockstep && cfg_.service.shared_clock && wallNs() - c.stamp_ns > watchdog_ns;
        logCommand(d, c, now, !too_old);
        if (too_old) {
          ++report_.stale_commands;
          break;
        }
        const Vec4 u(c.u_f, c.u_s, c.u_z, c.u_psi);
        if (!u.allFinite()) break;  // a drone ignores a malformed command (and hovers on time-out)
        if (!opt_.lockstep) advanceLogged(d, now);  // the old command acted until now
        // The first command includes the manager's set-up (controller build, Newton start):
        // not a steady-state latency.
        const bool first = d.command_ns == INT64_MIN;
        if (!first && c.state_seq > 0 && c.state_seq <= d.seq && d.seq - c.state_seq < kSeqRing) {
          const int64_t sent = d.published_ns[c.state_seq % kSeqRing];
          if (report_.latency_us.size() < report_.latency_us.capacity()) {
            report_.latency_us.push_back((now - sent) * 1e-3);
          }
        }
        d.command = u;
        d.hover_commanded = c.mode != fleetmpc_msg_MODE_TRACKING;
        d.command_ns = now;
        if (opt_.lockstep && c.state_seq >= d.awaited_seq) d.got_command = true;
        break;
      }
    }
    dds_return_loan(command_reader_, samples, n);
    if (n < kBatch) break;
  }
}

void DroneSimulator::publish(SimDrone& d, const Vec6& x, int64_t stamp, int64_t now) {
  fleetmpc_msg_DroneState s{};
  s.drone_id = static_cast<uint32_t>(d.id);
  s.seq = ++d.seq;
  s.stamp_ns = stamp;
  setStateFields(s, x);
  d.published_ns[s.seq % kSeqRing] = now;
  d.published_stamp[s.seq % kSeqRing] = stamp;
  ddsCheck(dds_write(d.writer, &s), "write state");
}

bool DroneSimulator::fromManager(uint64_t writer, int64_t now) {
  const auto watchdog_ns = static_cast<int64_t>(cfg_.service.watchdog * 1e9);
  if (!has_manager_ || writer == manager_ || now - manager_heard_ns_ > watchdog_ns) {
    if (has_manager_ && writer != manager_ && !opt_.quiet)
      std::fprintf(stderr, "[sim] a new manager writer took over (the last one was silent)\n");
    has_manager_ = true;
    manager_ = writer;
    manager_heard_ns_ = now;
    return true;
  }
  ++report_.rogue_commands;
  // One line per second at most: a flood of rogue commands gives a count, not megabytes.
  if (!opt_.quiet && now - rogue_reported_ns_ > 1'000'000'000LL) {
    std::fprintf(stderr,
                 "[sim] rogue_command: %ld commands from a second writer ignored so far "
                 "(the drones obey only the manager writer heard first)\n",
                 report_.rogue_commands);
    rogue_reported_ns_ = now;
  }
  return false;
}

void DroneSimulator::logTruth(const SimDrone& d, int64_t t) {
  if (!truth_.get()) return;
  const Vec6& x = d.plant.state();
  std::fprintf(truth_.get(), "%lld,%d,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%d\n",
               static_cast<long long>(t), d.id, x[0], x[1], x[2], x[3], x[4], x[5],
               d.hovering ? 1 : 0);
}

void DroneSimulator::logCommand(const SimDrone& d, const fleetmpc_msg_VelocityCommand& c,
                                int64_t now, bool applied) {
  if (!command_log_.get()) return;
  // Age of the state the command was computed from: receipt minus its publication. A sequence
  // number this simulator never published (0, or one of another run) has no age (nan); one older
  // than the ring, at least the ring's span.
  // computed_age: the command's stamp minus its state's (how old the state was when the manager
  // computed the command; shared clock).
  double age = std::numeric_limits<double>::quiet_NaN(), computed_age = age;
  if (c.state_seq > 0 && c.state_seq <= d.seq) {
    const bool in_ring = d.seq - c.state_seq < kSeqRing;
    age = in_ring ? (now - d.published_ns[c.state_seq % kSeqRing]) * 1e-9
                  : (d.seq - c.state_seq) / cfg_.service.state_rate;
    if (in_ring) computed_age = (c.stamp_ns - d.published_stamp[c.state_seq % kSeqRing]) * 1e-9;
  }
  std::fprintf(command_log_.get(), "%lld,%d,%d,%llu,%.6f,%.6f,%d\n", static_cast<long long>(now),
               d.id, static_cast<int>(c.mode), static_cast<unsigned long long>(c.state_seq), age,
               computed_age, applied ? 1 : 0);
}

void DroneSimulator::flushLogs(int64_t now) {
  if (now - logs_flushed_ns_ < kLogFlushNs) return;
  truth_.flush();
  command_log_.flush();
  logs_flushed_ns_ = now;
}

SimulatorReport DroneSimulator::runRealtime() {
  const auto period = static_cast<int64_t>(1e9 / cfg_.service.state_rate);
  const int64_t start = monotonicNs();
  const int64_t end =
      opt_.duration_s > 0 ? start + static_cast<int64_t>(opt_.duration_s * 1e9) : INT64_MAX;
  for (SimDrone& d : drones_) d.sim_ns = start;
  int64_t next_pub = start;
  std::array<dds_attach_t, 1> triggered{};
  while (!stopRequested()) {
    int64_t now = monotonicNs();
    if (now >= end) break;
    if (now < next_pub) {
      dds_waitset_wait(waitset_, triggered.data(), triggered.size(),
                       std::min<int64_t>(next_pub - now, 50'000'000));
    }
    now = monotonicNs();
    takeCommands(now);
    if (now < next_pub) continue;
    for (SimDrone& d : drones_) {
      advanceLogged(d, next_pub);
      // Measurement: noise on the true state, then the configured delay.
      const int n = static_cast<int>(d.delay_line.size());
      d.delay_line[d.delay_head] = noise_.apply(d.plant.state());
      d.delay_head = (d.delay_head + 1) % n;
      publish(d, d.delay_line[d.delay_head], wallNs(), monotonicNs());
      logTruth(d, next_pub);
    }
    flushStates();
    flushLogs(now);
    ++report_.steps;
    next_pub += period;
    if (next_pub < now) next_pub = now + period;  // overloaded: skip, do not burst
  }
  return report_;
}

SimulatorReport DroneSimulator::runLockstep() {
  const double dt = cfg_.controlPeriod();
  const int substeps = static_cast<int>(std::lround(dt / cfg_.scenario.plant.step));
  const double h = dt / substeps;
  const long steps = opt_.duration_s > 0 ? std::lround(opt_.duration_s / dt) : -1;
  // The manager must see step 0: wait until it reads states and writes commands.
  bool matched = waitForMatch(command_reader_, 1, 60.0);
  for (const Entity& w : state_writers_) matched = matched && waitForMatch(w, 1, 60.0);
  if (!matched) {
    if (stopRequested()) return report_;
    throw std::runtime_error("sim --lockstep: no fleet manager matched on domain " +
                             std::to_string(cfg_.service.domain_id) + " within 60 s");
  }
  const int64_t start = monotonicNs();
  std::array<dds_attach_t, 1> triggered{};
  for (long k = 0; (steps < 0 || k < steps) && !stopRequested(); ++k) {
    if (opt_.paced) sleepUntilMonotonic(start + static_cast<int64_t>(std::llround(k * dt * 1e9)));
    const int64_t stamp = std::llround(k * dt * 1e9);
    // Same order of noise draws as `run`: drone by drone at each update.
    for (SimDrone& d : drones_) {
      d.got_command = false;
      d.measured = noise_.apply(d.plant.state());
      publish(d, d.measured, stamp, monotonicNs());
      d.awaited_seq = d.seq;
      logTruth(d, monotonicNs());
    }
    flushStates();
    flushLogs(monotonicNs());
    const int64_t give_up = monotonicNs() + 10'000'000'000LL;
    int64_t resend = monotonicNs() + 1'000'000'000LL;
    for (;;) {
      bool all = true;
      for (const SimDrone& d : drones_) all = all && d.got_command;
      if (all || stopRequested()) break;
      const int64_t now = monotonicNs();
      if (now > give_up) {
        throw std::runtime_error("sim --lockstep: no command for step " + std::to_string(k) +
                                 " within 10 s (is `fleetmpc serve --lockstep` running?)");
      }
      if (now > resend) {  // the state sample is best effort: it may have been lost
        // The same measurement again (so a lost sample does not change the run), with a new
        // sequence number; the command for the first sample (a slow manager) still counts.
        for (SimDrone& d : drones_) {
          if (!d.got_command) publish(d, d.measured, stamp, now);
        }
        flushStates();
        resend = now + 1'000'000'000LL;
      }
      dds_waitset_wait(waitset_, triggered.data(), triggered.size(), DDS_MSECS(50));
      takeCommands(monotonicNs());
    }
    for (SimDrone& d : drones_) {
      for (int s = 0; s < substeps; ++s) {
        if (d.hover_commanded) {
          d.plant.stepHover(cfg_.scenario.failsafe.hover_time_constant, h);
        } else {
          d.plant.step(d.command, h);
        }
      }
    }
    ++report_.steps;
  }
  return report_;
}

}  // namespace

SimulatorReport runDroneSimulator(const FleetConfig& config, const SimulatorOptions& options) {
  DroneSimulator s(config, options);
  return s.run();
}

}  // namespace fleetmpc::service
