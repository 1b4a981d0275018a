#pragma once
// AR.Drone 2.0 navdata (UDP 5554), without sockets. Layout (SDK 2.0 developer guide, ch. 7;
// NOTES.md): little-endian; uint32 header 0x55667788 (0x55667789 also seen), uint32 drone state
// bits, uint32 sequence number, uint32 vision flag, then options {uint16 tag, uint16 size in
// bytes including these 4, payload}. Tag 0 = demo: uint32 ctrl_state (major state in the high 16
// bits), uint32 battery %, float theta, phi, psi (milli-degrees), int32 altitude (mm), float vx,
// vy, vz (mm/s, body frame), more fields we do not read. Tag 0xFFFF = checksum: uint32 sum of
// every byte before that option.
#include <cstddef>
#include <cstdint>
#include <string>

namespace fleetmpc::bridge {

constexpr uint32_t kNavdataHeader = 0x55667788u;
constexpr uint32_t kNavdataHeaderAlt = 0x55667789u;
constexpr uint16_t kNavdataDemoTag = 0;
constexpr uint16_t kNavdataChecksumTag = 0xFFFF;
/// The demo payload fields we read: ctrl_state .. vz, 9 x 4 bytes (the option is larger).
constexpr std::size_t kNavdataDemoMinPayload = 36;

/// Drone state bits (SDK 2.0 config.h: ARDRONE_FLY_MASK, ARDRONE_VBAT_LOW,
/// ARDRONE_COM_WATCHDOG_MASK, ARDRONE_EMERGENCY_MASK; bit 30 is not in NOTES.md: from the guide's
/// list, verify on a drone).
constexpr uint32_t kStateFlying = 1u << 0;
constexpr uint32_t kStateLowBattery = 1u << 15;
constexpr uint32_t kStateComWatchdog = 1u << 30;
constexpr uint32_t kStateEmergency = 1u << 31;

/// Major control states (high 16 bits of ctrl_state).
enum class ArdroneControlState : uint16_t {
  kDefault = 0,
  kInit = 1,
  kLanded = 2,
  kFlying = 3,
  kHovering = 4,
  kTest = 5,
  kTakingOff = 6,
  kGotoFix = 7,
  kLanding = 8,
  kLooping = 9,
};

struct Navdata {
  uint32_t header = 0;
  uint32_t state = 0;     ///< drone state bits
  uint32_t sequence = 0;  ///< increases per datagram; restarts after a reboot
  uint32_t vision_flag = 0;
  bool has_demo = false;
  uint32_t ctrl_state = 0;
  uint32_t battery_pct = 0;
  double theta_deg = 0, phi_deg = 0, psi_deg = 0;  ///< pitch, roll, yaw [deg]
  double altitude_m = 0;
  double vx = 0, vy = 0, vz = 0;  ///< body frame [m/s]
  uint32_t checksum = 0;
  ArdroneControlState controlState() const {
    return static_cast<ArdroneControlState>(ctrl_state >> 16);
  }
  bool flying() const { return state & kStateFlying; }
  bool lowBattery() const { return state & kStateLowBattery; }
  bool comWatchdog() const { return state & kStateComWatchdog; }
  bool emergency() const { return state & kStateEmergency; }
};

/// Parses one navdata datagram. The checksum option is required (a datagram cut short loses it)
/// and must match. On failure returns false and sets *error to a message naming the fault and
/// the byte offset, e.g. "navdata: checksum 0x00001234 does not match the bytes' sum 0x00001235";
/// *out is then unspecified.
bool parseNavdata(const uint8_t* data, std::size_t size, Navdata* out, std::string* error);

/// The sum of the bytes [0, size) as the checksum option holds it.
uint32_t navdataChecksum(const uint8_t* data, std::size_t size);

}  // namespace fleetmpc::bridge
