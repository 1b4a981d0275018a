#pragma once
// What a drone bridge does at every tick, free of sockets and DDS (testable with made-up clocks):
// fly the manager's tracking commands, hover on the watchdog and for every other mode, take off
// and land when asked, land on low battery, follow the drone's own reports (flying state, link,
// reboots). The processes (bridge_process.cpp) feed it commands and telemetry and send what
// tick() asks for in their drone's protocol. docs/driver-guide.md "The driver's duties".
#include <cstdint>
#include <string>
#include <vector>

#include "fleetmpc/core/types.hpp"

namespace fleetmpc::bridge {

/// DroneHealth.flying (FleetTypes.idl).
enum class FlyingState : uint8_t {
  kUnknown = 0,  ///< no telemetry yet
  kLanded = 1,
  kTakingOff = 2,
  kFlying = 3,
  kHovering = 4,
  kLanding = 5,
  kEmergency = 6,
};
/// DroneHealth.link.
enum class LinkState : uint8_t {
  kWaiting = 0,  ///< no telemetry heard yet
  kOk = 1,
  kLost = 2,  ///< no valid telemetry for telemetry_timeout
};
/// DroneHealth.bridge_mode: what the bridge sends now.
enum class BridgeMode : uint8_t {
  kHoverNoCommand = 0,  ///< flying, no command heard yet: hover
  kTracking = 1,        ///< the manager's tracking command
  kHoverWatchdog = 2,   ///< no command for the watchdog time, or the link not ok: hover
  kHoverMode = 3,       ///< the command's mode is not tracking: hover
  kTakingOff = 4,
  kLanding = 5,
  kGrounded = 6,  ///< on the ground (or in emergency): nothing to fly
};
const char* toString(FlyingState s);
const char* toString(LinkState s);
const char* toString(BridgeMode m);

/// Ranges as the service's (ServiceSettings); the process validates its options against them.
struct BridgeSettings {
  double watchdog_s = 0.25;          ///< (0, 5] service.watchdog
  double telemetry_timeout_s = 0.5;  ///< (0, 10] no valid telemetry this long: link lost
  double low_battery_pct = 20.0;     ///< [0, 100] land at or below (and on the drone's own flag)
  bool shared_clock = true;          ///< service.shared_clock: drop commands older than watchdog
  bool takeoff = false;              ///< take off once the drone reports landed
  /// [s] [0, 600] airborne with no command this long (the manager is gone): land; 0: hover until
  /// commands come back (the battery lands it in the end).
  double land_after_s = 5.0;
};

/// One telemetry sample, in the bridge's terms (from navdata or the Tello state string).
struct Telemetry {
  FlyingState flying = FlyingState::kUnknown;
  double battery_pct = -1.0;  ///< < 0: unknown
  bool low_battery = false;   ///< the drone's own low-battery flag
  bool com_watchdog = false;  ///< the drone reports a command gap (AR.Drone state bit 30)
  bool has_sequence = false;  ///< sequence counts datagrams (AR.Drone); false: none (Tello)
  uint32_t sequence = 0;
};

struct BridgeEvent {
  std::string code, text;
};

/// What to send at this tick.
struct BridgeOutput {
  enum class Ref { kNone, kTakeoff, kLand };
  Ref ref = Ref::kNone;  ///< AR.Drone: AT*REF (every tick while a take-off or landing is wanted)
  bool progressive = false;  ///< false: the drone's own hover (PCMD flag 0, rc 0 0 0 0)
  Vec4 u = Vec4::Zero();     ///< the model's inputs, with progressive
  bool comwdg = false;       ///< reset the drone's communication watchdog first
  bool restart = false;      ///< the drone rebooted: restart sequence numbers, redo the set-up
};

class BridgeLogic {
 public:
  explicit BridgeLogic(const BridgeSettings& s);
  /// A VelocityCommand for this drone (writer: its DDS publication handle). Commands come from
  /// the first manager writer heard; another writer's are ignored (counted, an event) unless the
  /// first has been silent for the watchdog. Non-finite inputs and (shared clock) commands
  /// stamped longer than the watchdog ago are not flown. Returns whether it was taken.
  bool onCommand(const Vec4& u, uint8_t mode, int64_t stamp_ns, uint64_t writer, int64_t now_ns,
                 int64_t wall_ns);
  void onTelemetry(const Telemetry& t, int64_t now_ns);
  /// A datagram that is not valid telemetry (garbage, bad checksum, truncated): counted and
  /// reported (one event a second at most), never taken.
  void onBadTelemetry(const std::string& error, int64_t now_ns);
  /// Land now (SIGINT, an operator), and stay down.
  void requestLand(const std::string& reason, int64_t now_ns);
  BridgeOutput tick(int64_t now_ns);

  BridgeMode mode() const { return mode_; }
  FlyingState flying() const { return flying_; }
  LinkState link() const { return link_; }
  double battery() const { return battery_; }
  /// Seconds since the last valid telemetry; < 0 if none yet.
  double telemetryAge(int64_t now_ns) const {
    return has_telemetry_ ? (now_ns - telemetry_ns_) * 1e-9 : -1.0;
  }
  bool landRequested() const { return want_ == Want::kLand; }
  /// When the watchdog of the last command runs out (monotonic ns): the process ticks then too,
  /// so the hover starts on time, not up to a period late. INT64_MAX: no command.
  int64_t watchdogDeadline() const {
    return has_command_ ? command_ns_ + static_cast<int64_t>(s_.watchdog_s * 1e9) + 1 : INT64_MAX;
  }
  uint64_t commandsTaken() const { return commands_taken_; }
  uint64_t commandsIgnored() const { return commands_ignored_; }
  uint64_t badTelemetry() const { return bad_telemetry_; }
  /// The events since the last call.
  std::vector<BridgeEvent> takeEvents();

 private:
  enum class Want { kNothing, kFly, kLand };
  void event(const std::string& code, const std::string& text);
  void setMode(BridgeMode m, int64_t now_ns, bool link_cause = false);
  BridgeSettings s_;
  Want want_ = Want::kNothing;
  BridgeMode mode_ = BridgeMode::kGrounded;
  FlyingState flying_ = FlyingState::kUnknown;
  LinkState link_ = LinkState::kWaiting;
  double battery_ = -1.0;
  bool has_telemetry_ = false, has_sequence_ = false, com_watchdog_ = false, restart_ = false;
  bool was_airborne_ = false, reported_no_telemetry_ = false;
  bool hover_for_link_ = false;  // mode_ kHoverWatchdog because the link is not ok
  int64_t telemetry_ns_ = 0;
  uint32_t last_sequence_ = 0;
  bool has_command_ = false;
  Vec4 u_ = Vec4::Zero();
  bool tracking_ = false;
  int64_t command_ns_ = 0;
  int64_t first_tick_ns_ = INT64_MIN;
  bool has_manager_ = false;
  uint64_t manager_ = 0;
  int64_t manager_heard_ns_ = 0;
  uint64_t commands_taken_ = 0, commands_ignored_ = 0, bad_telemetry_ = 0;
  uint64_t unreported_bad_ = 0, unreported_ignored_ = 0;
  int64_t bad_reported_ns_ = INT64_MIN / 2, ignored_reported_ns_ = INT64_MIN / 2;
  std::vector<BridgeEvent> events_;
};

}  // namespace fleetmpc::bridge
