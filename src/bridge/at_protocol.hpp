#pragma once
// The Parrot AR.Drone 2.0 AT command protocol (UDP 5556), without sockets: the strings a bridge
// sends. Values from Parrot's SDK 2.0 developer guide (docs/driver-guide.md#ardrone-20 and
// /work/shared/NOTES.md list what was checked): AT*PCMD=<seq>,<flag>,<roll>,<pitch>,<gaz>,<yaw>\r
// with the float arguments sent as the decimal int32 of their IEEE-754 bits.
#include <cstdint>
#include <string>

#include "fleetmpc/core/types.hpp"

namespace fleetmpc::bridge {

/// The IEEE-754 single-precision bits of v as a signed int32 (the AT protocol's float argument):
/// 0.5 -> 1056964608, -0.8 -> -1085485875.
int32_t atFloat(float v);

/// AR.Drone PCMD arguments, each in [-1, 1] (fractions of the drone's configured maxima).
struct ArdroneAxes {
  float roll = 0, pitch = 0, gaz = 0, yaw = 0;
};

/// The model's inputs u = (u_f, u_s, u_z, u_psi) of eq. (3) (x forward, y left, z up, psi
/// counter-clockwise) as AR.Drone axes (pitch < 0 flies forward, roll < 0 left, gaz > 0 up,
/// yaw > 0 clockwise): pitch = -u_f, roll = -u_s, gaz = u_z, yaw = -u_psi. Each input is clamped
/// to [-1, 1]; a non-finite one becomes 0 (callers reject such commands before).
ArdroneAxes ardroneAxes(const Vec4& u);
/// The inverse (a fake drone, tests): u from the axes.
Vec4 modelInputs(const ArdroneAxes& a);

/// AT*REF arguments: bits 18, 20, 22, 24 and 28 are always set (0x11540000); bit 9 asks for
/// take-off (flying), bit 8 toggles the emergency state.
constexpr int32_t kRefLand = 290717696;       // 0x11540000
constexpr int32_t kRefTakeoff = 290718208;    // 0x11540200
constexpr int32_t kRefEmergency = 290717952;  // 0x11540100

/// Builds AT commands with increasing sequence numbers. The drone ignores a command whose
/// sequence number is not above the last one it took, except 1, which resets its counter: a
/// new bridge process (or a rebooted drone) starts at 1.
class AtEncoder {
 public:
  /// AT*PCMD. progressive false: the drone's own hover ("AT*PCMD=<seq>,0,0,0,0,0\r"), whatever
  /// the axes; true: flag 1 and the four axes.
  std::string pcmd(bool progressive, const ArdroneAxes& a);
  std::string ref(int32_t argument);
  std::string takeoff() { return ref(kRefTakeoff); }
  std::string land() { return ref(kRefLand); }
  std::string emergency() { return ref(kRefEmergency); }
  /// AT*COMWDG: resets the drone's communication watchdog (state bit 30).
  std::string comwdg();
  /// AT*CONFIG=<seq>,"key","value" (e.g. general:navdata_demo TRUE for the demo option).
  std::string config(const std::string& key, const std::string& value);
  /// AT*FTRIM: flat-trim calibration, on the ground only.
  std::string ftrim();
  uint32_t lastSeq() const { return seq_; }
  /// The next command carries sequence number 1 (after a drone reboot).
  void restart() { seq_ = 0; }

 private:
  uint32_t seq_ = 0;
};

}  // namespace fleetmpc::bridge
