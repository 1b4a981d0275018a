#include "bridge_process.hpp"

#include <algorithm>
#include <array>
#include <cstdio>
#include <memory>
#include <stdexcept>

#include "at_protocol.hpp"
#include "dds_support.hpp"
#include "navdata.hpp"
#include "tello.hpp"
#include "udp.hpp"

namespace fleetmpc::bridge {
namespace {

using service::Entity;
using service::monotonicNs;
using service::wallNs;

constexpr int64_t kHealthPeriodNs = 100'000'000;  // DroneHealth at 10 Hz (and on events)
constexpr int64_t kRetriggerNs = 1'000'000'000;   // no telemetry this long: ask for it again

// One drone's protocol: set-up, what a tick sends, telemetry read into the logic.
class DroneLink {
 public:
  virtual ~DroneLink() = default;
  virtual void send(const BridgeOutput& o, int64_t now) = 0;
  /// Reads every waiting datagram (waiting up to timeout_ns for the first) into the logic.
  virtual void poll(BridgeLogic& logic, int64_t timeout_ns) = 0;
};

FlyingState fromNavdata(const Navdata& n) {
  if (n.emergency()) return FlyingState::kEmergency;
  if (!n.has_demo) return n.flying() ? FlyingState::kFlying : FlyingState::kLanded;
  switch (n.controlState()) {
    case ArdroneControlState::kLanded:
    case ArdroneControlState::kDefault:
    case ArdroneControlState::kInit:
      return FlyingState::kLanded;
    case ArdroneControlState::kTakingOff:
      return FlyingState::kTakingOff;
    case ArdroneControlState::kLanding:
      return FlyingState::kLanding;
    case ArdroneControlState::kHovering:
      return FlyingState::kHovering;
    default:
      return n.flying() ? FlyingState::kFlying : FlyingState::kLanded;
  }
}

// AR.Drone 2.0: AT commands to <ip>:5556, navdata from <ip>:5554 (NOTES.md): any byte sent to
// 5554 starts the stream towards the sender's port; AT*CONFIG general:navdata_demo TRUE selects
// the demo option. Every tick's commands go in one datagram (the drone takes several per packet).
class ArdroneLink : public DroneLink {
 public:
  ArdroneLink(const BridgeOptions& o)
      : at_to_(ipv4Address(o.ip, o.command_port ? o.command_port : 5556, "--ip")),
        nav_to_(ipv4Address(o.ip, o.telemetry_port ? o.telemetry_port : 5554, "--ip")),
        at_(o.local_ip, 0),
        nav_(o.local_ip, 0),
        quiet_(o.quiet) {
    setUp(monotonicNs());
  }
  void send(const BridgeOutput& o, int64_t now) override {
    if (o.restart) {
      enc_.restart();
      setUp(now);
    } else if (now - heard_ns_ > kRetriggerNs && now - triggered_ns_ > kRetriggerNs) {
      setUp(now);  // no navdata: the drone rebooted, or the first trigger was lost
    }
    std::string d;
    if (o.comwdg) d += enc_.comwdg();
    if (o.ref == BridgeOutput::Ref::kTakeoff) d += enc_.takeoff();
    if (o.ref == BridgeOutput::Ref::kLand) d += enc_.land();
    d += enc_.pcmd(o.progressive, ardroneAxes(o.u));
    sendAt(d);
  }
  void poll(BridgeLogic& logic, int64_t timeout_ns) override {
    std::array<uint8_t, 4096> buf;
    for (long n; (n = nav_.receive(buf.data(), buf.size(), timeout_ns, nullptr)) > 0;) {
      timeout_ns = 0;
      Navdata nd;
      std::string err;
      const int64_t now = monotonicNs();
      if (!parseNavdata(buf.data(), static_cast<std::size_t>(n), &nd, &err)) {
        logic.onBadTelemetry(err, now);
        continue;
      }
      heard_ns_ = now;
      Telemetry t;
      t.flying = fromNavdata(nd);
      t.battery_pct = nd.has_demo ? static_cast<double>(nd.battery_pct) : -1.0;
      t.low_battery = nd.lowBattery();
      t.com_watchdog = nd.comWatchdog();
      t.has_sequence = true;
      t.sequence = nd.sequence;
      logic.onTelemetry(t, now);
    }
  }

 private:
  void setUp(int64_t now) {
    const uint8_t trigger[4] = {1, 0, 0, 0};
    std::string err;
    if (!nav_.sendTo(nav_to_, trigger, sizeof trigger, &err) && !quiet_)
      std::fprintf(stderr, "[bridge] navdata trigger: %s\n", err.c_str());
    sendAt(enc_.config("general:navdata_demo", "TRUE"));
    triggered_ns_ = now;
  }
  void sendAt(const std::string& d) {
    std::string err;
    if (!at_.sendTo(at_to_, d, &err) && !quiet_ && ++send_errors_ % 100 == 1)
      std::fprintf(stderr, "[bridge] AT send: %s (%ld so far)\n", err.c_str(), send_errors_);
  }
  sockaddr_in at_to_, nav_to_;
  UdpSocket at_, nav_;
  AtEncoder enc_;
  bool quiet_;
  int64_t heard_ns_ = INT64_MIN / 2, triggered_ns_ = 0;
  long send_errors_ = 0;
};

// Tello (SDK 2.0): text commands to <ip>:8889 ("command" enters SDK mode and is repeated until
// the drone answers ok; "takeoff", "land"; "rc a b c d" every tick, no answer), state strings to
// the local UDP 8890. The Tello has no hover flag: rc 0 0 0 0 is its hover (it holds position on
// its downward camera). Its flying state is not in the state string: taken from the answers to
// takeoff/land, the height (h > 0 cm: airborne) and the motor time (TelloMotorWatch).
class TelloLink : public DroneLink {
 public:
  TelloLink(const BridgeOptions& o)
      : to_(ipv4Address(o.ip, o.command_port ? o.command_port : 8889, "--ip")),
        cmd_(o.local_ip, 0),
        state_(o.local_ip, o.telemetry_port ? o.telemetry_port : 8890),
        quiet_(o.quiet) {}
  void send(const BridgeOutput& o, int64_t now) override {
    if (!sdk_mode_ || o.restart) {
      if (now - command_sent_ns_ > 1'000'000'000) {
        sendText("command");
        command_sent_ns_ = now;
      }
      sdk_mode_ = sdk_mode_ && !o.restart;
    }
    // take-off and land: one request per second until the answer (they take seconds)
    if (o.ref == BridgeOutput::Ref::kTakeoff && flying_ == FlyingState::kLanded &&
        now - ref_sent_ns_ > 1'000'000'000) {
      sendText("takeoff");
      ref_sent_ns_ = now;
      pending_ = FlyingState::kFlying;
    } else if (o.ref == BridgeOutput::Ref::kLand && flying_ != FlyingState::kLanded &&
               now - ref_sent_ns_ > 1'000'000'000) {
      sendText("land");
      ref_sent_ns_ = now;
      pending_ = FlyingState::kLanded;
    }
    sendText(telloRcCommand(o.progressive ? telloRc(o.u) : TelloRc{}));
  }
  void poll(BridgeLogic& logic, int64_t timeout_ns) override {
    std::array<uint8_t, 2048> buf;
    // Answers to commands: "ok" / "error ..."
    for (long n; (n = cmd_.receive(buf.data(), buf.size(), 0, nullptr)) > 0;) {
      const std::string answer(reinterpret_cast<const char*>(buf.data()), n);
      if (answer.rfind("ok", 0) == 0) {
        if (!sdk_mode_) {
          sdk_mode_ = true;
        } else if (pending_ != FlyingState::kUnknown) {
          flying_ = pending_;
          pending_ = FlyingState::kUnknown;
        }
      } else if (!quiet_) {
        std::fprintf(stderr, "[bridge] tello answered: %s\n", answer.c_str());
      }
    }
    for (long n; (n = state_.receive(buf.data(), buf.size() - 1, timeout_ns, nullptr)) > 0;) {
      timeout_ns = 0;
      const std::string text(reinterpret_cast<const char*>(buf.data()), n);
      TelloState s;
      std::string err;
      const int64_t now = monotonicNs();
      if (!parseTelloState(text, &s, &err)) {
        logic.onBadTelemetry(err, now);
        continue;
      }
      if (flying_ == FlyingState::kUnknown)
        flying_ = s.h_cm > 0 ? FlyingState::kFlying : FlyingState::kLanded;
      // No take-off or landing asked: the motors tell whether it came down (or went up) by
      // itself, e.g. its 15 s command timeout after a one-way link loss.
      const TelloMotorWatch::Verdict v = motors_.update(s, now);
      if (pending_ == FlyingState::kUnknown) {
        if (flying_ == FlyingState::kFlying && v == TelloMotorWatch::Verdict::kStopped) {
          flying_ = FlyingState::kLanded;
          if (!quiet_)
            std::fprintf(stderr,
                         "[bridge] tello: motor time %d s still for %.0f s, h %d cm: landed\n",
                         s.motor_time_s, TelloMotorWatch::kStillS, s.h_cm);
        } else if (flying_ == FlyingState::kLanded && v == TelloMotorWatch::Verdict::kRunning) {
          flying_ = FlyingState::kFlying;
        }
      }
      Telemetry t;
      t.flying = flying_;
      t.battery_pct = s.battery_pct;
      logic.onTelemetry(t, now);
    }
  }

 private:
  void sendText(const std::string& t) {
    std::string err;
    if (!cmd_.sendTo(to_, t, &err) && !quiet_ && ++send_errors_ % 100 == 1)
      std::fprintf(stderr, "[bridge] tello send: %s (%ld so far)\n", err.c_str(), send_errors_);
  }
  sockaddr_in to_;
  UdpSocket cmd_, state_;
  bool quiet_;
  bool sdk_mode_ = false;
  FlyingState flying_ = FlyingState::kUnknown, pending_ = FlyingState::kUnknown;
  TelloMotorWatch motors_;
  int64_t command_sent_ns_ = INT64_MIN / 2, ref_sent_ns_ = INT64_MIN / 2;
  long send_errors_ = 0;
};

class Bridge {
 public:
  Bridge(const service::FleetConfig& c, const BridgeOptions& o)
      : o_(o),
        logic_(o.logic),
        dds_(c.service.domain_id, names(c),
             service::resolveSecurity(c.service, "drone-" + std::to_string(o.drone_id))) {
    if (o.kind == DroneKind::kArdrone) {
      link_ = std::make_unique<ArdroneLink>(o);
    } else {
      link_ = std::make_unique<TelloLink>(o);
    }
    commands_ =
        service::makeCommandEndpoint(dds_.participant, dds_.command, service::Role::kReader);
    // Secured: its health in its drone's partition, where the manager reads it (a drone's
    // identity may write there only; tools/make-certs.sh).
    service::QosOptions h;
    if (dds_.secured) h.partition = service::droneStatePartition(o.drone_id);
    health_ = service::makeHealthEndpoint(dds_.participant, dds_.health, service::Role::kWriter, h);
    domain_ = c.service.domain_id;
  }

  BridgeReport run() {
    const int64_t start = monotonicNs();
    const int64_t end =
        o_.duration_s > 0 ? start + static_cast<int64_t>(o_.duration_s * 1e9) : INT64_MAX;
    const auto period = static_cast<int64_t>(o_.period_s * 1e9);
    int64_t next_tick = start, next_health = start, land_deadline = INT64_MAX;
    BridgeMode last_mode = logic_.mode();
    if (!o_.quiet)
      std::fprintf(stderr, "[bridge] drone %d (%s at %s), domain %d\n", o_.drone_id,
                   o_.kind == DroneKind::kArdrone ? "AR.Drone" : "Tello", o_.ip.c_str(),
                   dds_domain_id());
    for (;;) {
      int64_t now = monotonicNs();
      if (service::stopRequested() && land_deadline == INT64_MAX) {
        // SIGINT/SIGTERM: land first (when it may be airborne), then leave.
        service::clearStopRequest();
        land_deadline = now + static_cast<int64_t>(o_.land_timeout_s * 1e9);
        logic_.requestLand("stop requested (SIGINT/SIGTERM)", now);
      } else if (service::stopRequested()) {
        break;  // a second signal: leave now
      }
      if (land_deadline != INT64_MAX &&
          (logic_.flying() == FlyingState::kLanded || logic_.flying() == FlyingState::kEmergency ||
           logic_.link() != LinkState::kOk || now > land_deadline)) {
        if (now > land_deadline && !o_.quiet)
          std::fprintf(stderr, "[bridge] drone %d: not landed within %.1f s\n", o_.drone_id,
                       o_.land_timeout_s);
        break;
      }
      if (now >= end) break;
      const int64_t due = std::min(
          next_tick, logic_.watchdogDeadline() > now ? logic_.watchdogDeadline() : INT64_MAX);
      link_->poll(logic_, std::clamp<int64_t>(due - now, 0, 5'000'000));
      now = monotonicNs();
      const bool fresh = takeCommands(now);
      const bool watchdog_due =
          logic_.mode() == BridgeMode::kTracking && now >= logic_.watchdogDeadline();
      // A new command goes out at once (no wait for the tick); the tick keeps the drone's
      // watchdog fed and applies the bridge's own watchdog.
      if (fresh || watchdog_due || now >= next_tick) {
        link_->send(logic_.tick(now), now);
        ++report_.ticks;
        next_tick = now + period;
        if (logic_.mode() == BridgeMode::kHoverWatchdog && last_mode != BridgeMode::kHoverWatchdog)
          ++report_.watchdog_hovers;
        last_mode = logic_.mode();
      }
      std::vector<BridgeEvent> events = logic_.takeEvents();
      if (!events.empty() || now >= next_health) {
        publishHealth(events, now);
        next_health = now + kHealthPeriodNs;
      }
    }
    std::vector<BridgeEvent> events = logic_.takeEvents();
    publishHealth(events, monotonicNs());
    report_.commands = static_cast<long>(logic_.commandsTaken());
    report_.bad_datagrams = static_cast<long>(logic_.badTelemetry());
    report_.final_state = logic_.flying();
    return report_;
  }

 private:
  static service::TopicNames names(const service::FleetConfig& c) {
    service::TopicNames n;
    n.prefix = c.service.topic_prefix;
    return n;
  }
  int dds_domain_id() const { return domain_; }

  bool takeCommands(int64_t now) {
    constexpr int kBatch = 16;
    void* samples[kBatch] = {nullptr};
    dds_sample_info_t infos[kBatch];
    bool fresh = false;
    for (;;) {
      const int n = dds_take(commands_, samples, infos, kBatch, kBatch);
      if (n <= 0) break;
      for (int i = 0; i < n; ++i) {
        if (!infos[i].valid_data) continue;
        const auto& c = *static_cast<const fleetmpc_msg_VelocityCommand*>(samples[i]);
        if (static_cast<int>(c.drone_id) != o_.drone_id) continue;
        fresh = logic_.onCommand(Vec4(c.u_f, c.u_s, c.u_z, c.u_psi), c.mode, c.stamp_ns,
                                 infos[i].publication_handle, now, wallNs()) ||
                fresh;
      }
      dds_return_loan(commands_, samples, n);
      if (n < kBatch) break;
    }
    return fresh;
  }

  void publishHealth(const std::vector<BridgeEvent>& events, int64_t now) {
    fleetmpc_msg_DroneHealth h{};
    h.drone_id = static_cast<uint32_t>(o_.drone_id);
    h.source = fleetmpc_msg_HEALTH_SOURCE_BRIDGE;
    h.seq = ++health_seq_;
    h.stamp_ns = wallNs();
    h.flying = static_cast<uint8_t>(logic_.flying());
    h.link = static_cast<uint8_t>(logic_.link());
    h.bridge_mode = static_cast<uint8_t>(logic_.mode());
    h.battery_pct = logic_.battery();
    h.telemetry_age_s = logic_.telemetryAge(now);
    h.commands_flown = logic_.commandsTaken();
    h.commands_ignored = logic_.commandsIgnored();
    h.bad_datagrams = logic_.badTelemetry();
    std::array<fleetmpc_msg_StatusEvent, 8> ev{};
    uint32_t n = 0;
    for (const BridgeEvent& e : events) {
      if (!o_.quiet)
        std::fprintf(stderr, "[bridge] drone %d: %s: %s\n", o_.drone_id, e.code.c_str(),
                     e.text.c_str());
      if (n == ev.size()) continue;
      ev[n].drone_id = o_.drone_id;
      service::copyText(ev[n].code, e.code);
      service::copyText(ev[n].text, e.text);
      ++n;
    }
    h.events._buffer = ev.data();
    h.events._length = n;
    h.events._maximum = static_cast<uint32_t>(ev.size());
    h.events._release = false;
    dds_write(health_, &h);
  }

  BridgeOptions o_;
  BridgeLogic logic_;
  service::FleetTopics dds_;
  int domain_ = 0;
  std::unique_ptr<DroneLink> link_;
  Entity commands_, health_;
  uint64_t health_seq_ = 0;
  BridgeReport report_;
};

}  // namespace

BridgeReport runBridge(const service::FleetConfig& config, const BridgeOptions& options) {
  Bridge b(config, options);
  return b.run();
}

}  // namespace fleetmpc::bridge
