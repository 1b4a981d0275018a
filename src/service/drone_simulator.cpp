#include "drone_simulator.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "dds_support.hpp"
#include "fleetmpc/fleet/plant.hpp"

namespace fleetmpc::service {
namespace {

constexpr int kSeqRing = 1024;  // publication times kept for the latency measurement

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
};

class DroneSimulator {
 public:
  DroneSimulator(const FleetConfig& c, const SimulatorOptions& o)
      : cfg_(c),
        opt_(o),
        dds_(c.service.domain_id, names(c), resolveSecurity(c.service, defaultIdentity(c))),
        noise_(c.scenario.plant.noise_std, c.scenario.plant.seed) {
    const PlantSettings& pl = cfg_.scenario.plant;
    const int delay_ticks =
        static_cast<int>(std::lround(cfg_.service.sim_latency * cfg_.service.state_rate));
    for (const DroneSpec& d : cfg_.scenario.drones) {
      SimDrone s(d.id, SimulatedDrone(pl.has_model ? pl.model : d.model, pl.lag_z, pl.lag_psi,
                                      d.initial_state));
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
  void takeCommands(int64_t now);
  void publish(SimDrone& d, const Vec6& measured, int64_t stamp, int64_t now);
  SimulatorReport runRealtime();
  SimulatorReport runLockstep();

  FleetConfig cfg_;
  SimulatorOptions opt_;
  FleetTopics dds_;
  StateNoise noise_;
  std::vector<SimDrone> drones_;
  std::vector<Entity> state_writers_;
  Entity command_reader_, waitset_;
  SimulatorReport report_;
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
      for (SimDrone& d : drones_) {
        if (d.id != static_cast<int>(c.drone_id)) continue;
        const Vec4 u(c.u_f, c.u_s, c.u_z, c.u_psi);
        if (!u.allFinite()) break;  // a drone ignores a malformed command (and hovers on time-out)
        if (!opt_.lockstep) advanceTo(d, now);  // the old command acted until now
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
  ddsCheck(dds_write(d.writer, &s), "write state");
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
      advanceTo(d, next_pub);
      // Measurement: noise on the true state, then the configured delay.
      const int n = static_cast<int>(d.delay_line.size());
      d.delay_line[d.delay_head] = noise_.apply(d.plant.state());
      d.delay_head = (d.delay_head + 1) % n;
      publish(d, d.delay_line[d.delay_head], wallNs(), monotonicNs());
    }
    flushStates();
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
    }
    flushStates();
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
