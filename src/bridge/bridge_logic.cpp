#include "bridge_logic.hpp"

#include <cmath>
#include <cstdio>

namespace fleetmpc::bridge {
namespace {

constexpr int64_t kReportEveryNs = 1'000'000'000;  // repeated faults: one event a second at most

bool airborne(FlyingState f) {
  return f == FlyingState::kFlying || f == FlyingState::kHovering || f == FlyingState::kTakingOff ||
         f == FlyingState::kLanding;
}

std::string fmt(const char* f, double a, double b = 0) {
  char t[96];
  std::snprintf(t, sizeof t, f, a, b);
  return t;
}

}  // namespace

const char* toString(FlyingState s) {
  switch (s) {
    case FlyingState::kUnknown:
      return "unknown";
    case FlyingState::kLanded:
      return "landed";
    case FlyingState::kTakingOff:
      return "taking-off";
    case FlyingState::kFlying:
      return "flying";
    case FlyingState::kHovering:
      return "hovering";
    case FlyingState::kLanding:
      return "landing";
    case FlyingState::kEmergency:
      return "emergency";
  }
  return "?";
}
const char* toString(LinkState s) {
  switch (s) {
    case LinkState::kWaiting:
      return "waiting";
    case LinkState::kOk:
      return "ok";
    case LinkState::kLost:
      return "lost";
  }
  return "?";
}
const char* toString(BridgeMode m) {
  switch (m) {
    case BridgeMode::kHoverNoCommand:
      return "hover-no-command";
    case BridgeMode::kTracking:
      return "tracking";
    case BridgeMode::kHoverWatchdog:
      return "hover-watchdog";
    case BridgeMode::kHoverMode:
      return "hover-mode";
    case BridgeMode::kTakingOff:
      return "taking-off";
    case BridgeMode::kLanding:
      return "landing";
    case BridgeMode::kGrounded:
      return "grounded";
  }
  return "?";
}

BridgeLogic::BridgeLogic(const BridgeSettings& s) : s_(s) {
  if (s_.takeoff) want_ = Want::kFly;
}

void BridgeLogic::event(const std::string& code, const std::string& text) {
  events_.push_back({code, text});
}

std::vector<BridgeEvent> BridgeLogic::takeEvents() {
  std::vector<BridgeEvent> e;
  e.swap(events_);
  return e;
}

bool BridgeLogic::onCommand(const Vec4& u, uint8_t mode, int64_t stamp_ns, uint64_t writer,
                            int64_t now_ns, int64_t wall_ns) {
  const auto watchdog = static_cast<int64_t>(s_.watchdog_s * 1e9);
  const char* why = nullptr;
  if (has_manager_ && writer != manager_ && now_ns - manager_heard_ns_ <= watchdog) {
    why = "rogue_command";  // a second manager writer while the first one speaks
  } else if (!u.allFinite()) {
    why = "bad_command";
  } else if (s_.shared_clock && wall_ns - stamp_ns > watchdog) {
    why = "stale_command";  // waited longer than the watchdog: the drone hovers meanwhile
  }
  if (why) {
    ++commands_ignored_;
    ++unreported_ignored_;
    if (now_ns - ignored_reported_ns_ >= kReportEveryNs) {
      event(why, std::to_string(unreported_ignored_) + " command(s) not flown (" + why + ")");
      unreported_ignored_ = 0;
      ignored_reported_ns_ = now_ns;
    }
    return false;
  }
  if (has_manager_ && writer != manager_)
    event("manager_changed", "a new manager writer took over (the last one was silent)");
  has_manager_ = true;
  manager_ = writer;
  manager_heard_ns_ = now_ns;
  has_command_ = true;
  u_ = u;
  tracking_ = mode == 0;  // MODE_TRACKING; every other mode means hover
  command_ns_ = now_ns;
  ++commands_taken_;
  return true;
}

void BridgeLogic::onTelemetry(const Telemetry& t, int64_t now_ns) {
  if (has_sequence_ && t.has_sequence && t.sequence < last_sequence_ &&
      last_sequence_ - t.sequence > 1000) {
    // A counter that starts again from near zero: the drone rebooted (or another drone answers).
    // It forgot our sequence numbers and its navdata set-up.
    restart_ = true;
    event("drone_rebooted", "telemetry sequence restarted (" + std::to_string(last_sequence_) +
                                " -> " + std::to_string(t.sequence) + ")");
  } else if (has_sequence_ && t.has_sequence && t.sequence <= last_sequence_) {
    return;  // a reordered or repeated datagram: older than what we have
  }
  has_sequence_ = t.has_sequence;
  last_sequence_ = t.sequence;
  if (link_ != LinkState::kOk) {
    event("link_ok", link_ == LinkState::kLost ? "telemetry heard again" : "telemetry heard");
    link_ = LinkState::kOk;
  }
  has_telemetry_ = true;
  telemetry_ns_ = now_ns;
  com_watchdog_ = com_watchdog_ || t.com_watchdog;
  const bool in_air = [](FlyingState f) {
    return f == FlyingState::kFlying || f == FlyingState::kHovering;
  }(t.flying) && (flying_ == FlyingState::kFlying || flying_ == FlyingState::kHovering);
  if (t.flying != flying_ && in_air) {
    flying_ = t.flying;  // flying <-> hovering follows every command: not an event
  } else if (t.flying != flying_) {
    event("flying_state", std::string(toString(flying_)) + " -> " + toString(t.flying));
    if (was_airborne_ && t.flying == FlyingState::kLanded && want_ == Want::kFly) {
      // Down without being told (its own low-battery landing, a lost link, a reboot): no
      // automatic take-off again.
      want_ = Want::kNothing;
      event("landed_by_drone", "the drone landed by itself: no take-off until asked");
    }
    if (t.flying == FlyingState::kEmergency) {
      want_ = Want::kNothing;
      event("emergency", "the drone reports emergency (motors cut)");
    }
    flying_ = t.flying;
  }
  if (airborne(flying_)) was_airborne_ = true;
  if (t.flying == FlyingState::kLanded) was_airborne_ = false;
  battery_ = t.battery_pct;
  if (airborne(flying_) && want_ != Want::kLand &&
      (t.low_battery || (t.battery_pct >= 0 && t.battery_pct <= s_.low_battery_pct))) {
    requestLand(t.low_battery
                    ? "the drone's low-battery flag"
                    : fmt("battery %.0f%% at or below %.0f%%", t.battery_pct, s_.low_battery_pct),
                now_ns);
  }
}

void BridgeLogic::onBadTelemetry(const std::string& error, int64_t now_ns) {
  ++bad_telemetry_;
  ++unreported_bad_;
  if (now_ns - bad_reported_ns_ >= kReportEveryNs) {
    event("bad_telemetry", std::to_string(unreported_bad_) + " datagram(s) ignored: " + error);
    unreported_bad_ = 0;
    bad_reported_ns_ = now_ns;
  }
}

void BridgeLogic::requestLand(const std::string& reason, int64_t /*now_ns*/) {
  if (want_ == Want::kLand) return;
  want_ = Want::kLand;
  event("landing", "landing: " + reason);
}

void BridgeLogic::setMode(BridgeMode m, int64_t now_ns, bool link_cause) {
  if (m == mode_ && link_cause == hover_for_link_) return;
  if (m == BridgeMode::kHoverWatchdog && link_cause) {
    // Commands still arrive: the link_lost / no_telemetry event said why and since when.
  } else if (m == BridgeMode::kHoverWatchdog) {
    event("watchdog", fmt("no command for %.3f s: hover", (now_ns - command_ns_) * 1e-9));
  } else if (mode_ == BridgeMode::kHoverWatchdog && m == BridgeMode::kTracking) {
    event("tracking", hover_for_link_ ? "telemetry link ok: tracking" : "commands again: tracking");
  }
  hover_for_link_ = m == BridgeMode::kHoverWatchdog && link_cause;
  mode_ = m;
}

BridgeOutput BridgeLogic::tick(int64_t now_ns) {
  BridgeOutput out;
  if (first_tick_ns_ == INT64_MIN) first_tick_ns_ = now_ns;
  const auto timeout = static_cast<int64_t>(s_.telemetry_timeout_s * 1e9);
  if (has_telemetry_ && link_ == LinkState::kOk && now_ns - telemetry_ns_ > timeout) {
    link_ = LinkState::kLost;
    event("link_lost",
          fmt("no valid telemetry for %.3f s: hover", (now_ns - telemetry_ns_) * 1e-9));
  }
  if (!has_telemetry_ && !reported_no_telemetry_ && now_ns - first_tick_ns_ > timeout) {
    reported_no_telemetry_ = true;
    event("no_telemetry", fmt("no valid telemetry in %.3f s since the start: hover",
                              (now_ns - first_tick_ns_) * 1e-9));
  }
  out.comwdg = com_watchdog_;
  com_watchdog_ = false;
  out.restart = restart_;
  restart_ = false;
  const bool down = flying_ == FlyingState::kLanded || flying_ == FlyingState::kEmergency;
  if (want_ == Want::kLand) {
    out.ref = BridgeOutput::Ref::kLand;
    setMode(down ? BridgeMode::kGrounded : BridgeMode::kLanding, now_ns);
    return out;
  }
  if (want_ == Want::kFly &&
      (down || flying_ == FlyingState::kUnknown || flying_ == FlyingState::kTakingOff)) {
    // Repeated until the drone reports flying (a single datagram may be lost).
    if (flying_ != FlyingState::kEmergency) out.ref = BridgeOutput::Ref::kTakeoff;
    setMode(BridgeMode::kTakingOff, now_ns);
    return out;
  }
  if (want_ == Want::kFly) out.ref = BridgeOutput::Ref::kTakeoff;  // keeps the fly bit set
  if (down) {
    setMode(BridgeMode::kGrounded, now_ns);
    return out;
  }
  // Airborne (or unknown without a take-off asked: fly what the manager says, hover otherwise).
  const auto watchdog = static_cast<int64_t>(s_.watchdog_s * 1e9);
  const auto land_after = static_cast<int64_t>(s_.land_after_s * 1e9);
  const int64_t silent_since = has_command_ ? command_ns_ : first_tick_ns_;
  if (land_after > 0 && now_ns - silent_since > land_after && airborne(flying_)) {
    requestLand(fmt("no command for %.1f s (land_after)", (now_ns - silent_since) * 1e-9), now_ns);
    out.ref = BridgeOutput::Ref::kLand;
    setMode(BridgeMode::kLanding, now_ns);
    return out;
  }
  if (!has_command_) {
    setMode(BridgeMode::kHoverNoCommand, now_ns);
  } else if (now_ns - command_ns_ > watchdog) {
    setMode(BridgeMode::kHoverWatchdog, now_ns);
  } else if (!tracking_) {
    setMode(BridgeMode::kHoverMode, now_ns);
  } else if (link_ != LinkState::kOk) {
    // Never heard, or lost: its state (flying? battery?) is unknown and it may not hear us
    // either; hover (its own failsafe acts if it does not).
    setMode(BridgeMode::kHoverWatchdog, now_ns, true);
  } else {
    setMode(BridgeMode::kTracking, now_ns);
    out.progressive = true;
    out.u = u_;
  }
  return out;
}

}  // namespace fleetmpc::bridge
