#pragma once
// The Ryze/DJI Tello SDK 2.0 text protocol, without sockets: commands to UDP 8889 ("command"
// enters SDK mode; "takeoff", "land", "rc a b c d"), the state string it sends to UDP 8890
// ("key:value;" pairs, e.g. "pitch:0;roll:0;yaw:-12;vgx:0;...;h:80;bat:87;...;\r\n").
#include <cstdint>
#include <map>
#include <string>

#include "fleetmpc/core/types.hpp"

namespace fleetmpc::bridge {

/// rc's four integers in [-100, 100]: a left/right (positive right), b forward/back (positive
/// forward), c up/down (positive up), d yaw (positive clockwise) (Tello SDK 2.0 user guide).
struct TelloRc {
  int a = 0, b = 0, c = 0, d = 0;
};

/// The model's u = (u_f, u_s, u_z, u_psi) (eq. 3: y left, psi counter-clockwise) as rc values:
/// a = -100 u_s, b = 100 u_f, c = 100 u_z, d = -100 u_psi, rounded, clamped to [-100, 100]; a
/// non-finite input becomes 0. The same mapping as the AR.Drone's, scaled.
TelloRc telloRc(const Vec4& u);
/// The inverse (a fake Tello, tests).
Vec4 modelInputs(const TelloRc& rc);
/// "rc a b c d"
std::string telloRcCommand(const TelloRc& rc);
/// Parses "rc a b c d" (a fake Tello): false with *error naming the fault for anything else.
bool parseTelloRc(const std::string& text, TelloRc* rc, std::string* error);

/// The state string's fields the bridge uses. Units as the SDK sends them.
struct TelloState {
  int pitch_deg = 0, roll_deg = 0, yaw_deg = 0;
  int vgx = 0, vgy = 0, vgz = 0;  ///< [dm/s] (SDK 2.0)
  int tof_cm = 0, h_cm = 0;       ///< time-of-flight distance, height above take-off
  int battery_pct = 0;
  int motor_time_s = 0;
};

/// Parses one state datagram. Every one of pitch, roll, yaw, vgx, vgy, vgz, tof, h, bat and
/// time must be there with an integer value; unknown keys are kept out of the result. False with
/// *error naming the key and fault ("tello state: bat: 'x' is not an integer").
bool parseTelloState(const std::string& text, TelloState* out, std::string* error);

/// Whether a Tello's motors run, from its state strings alone (the state has no flying flag):
/// `time` counts the seconds its motors have run (SDK 2.0 user guide), so it stands still on the
/// ground; `h` is the height above the take-off point. A Tello that landed by itself (its 15 s
/// command timeout, its own low-battery landing) shows `time` unchanged for kStillS and h <= 0.
class TelloMotorWatch {
 public:
  static constexpr double kStillS = 2.0;  ///< whole-second counter: 1 s could be one tick
  enum class Verdict { kUnsure, kRunning, kStopped };
  /// One valid state string at now_ns (monotonic). kStopped: `time` unchanged for kStillS and
  /// h <= 0; kRunning: `time` advanced within kStillS and h > 0; kUnsure otherwise (the first
  /// kStillS after the first sample, or the two disagree).
  Verdict update(const TelloState& s, int64_t now_ns);

 private:
  bool has_ = false, ticked_ = false;
  int motor_time_s_ = 0;
  int64_t changed_ns_ = 0;
};

}  // namespace fleetmpc::bridge
