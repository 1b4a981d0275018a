// Drone bridges without hardware, sockets or DDS: the AR.Drone AT strings byte for byte, navdata
// parsed from datagrams built here from the developer guide's layout, the Tello rc and state
// string, the bridge's tick logic on a made-up clock and the mocap filter on the simulator.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>
#include <vector>

#include "at_protocol.hpp"
#include "bridge_logic.hpp"
#include "fleetmpc/fleet/plant.hpp"
#include "mocap_filter.hpp"
#include "navdata.hpp"
#include "tello.hpp"

namespace fleetmpc::bridge {
namespace {

// --- AT protocol: expected strings computed by hand (python: struct.unpack('<i',
// struct.pack('<f', v))), not by the code under test.

TEST(AtProtocol, FloatArgumentsAreTheIeeeBitsAsSignedInt) {
  EXPECT_EQ(atFloat(0.5f), 1056964608);    // NOTES.md / developer guide example
  EXPECT_EQ(atFloat(-0.8f), -1085485875);  // NOTES.md / developer guide example
  EXPECT_EQ(atFloat(0.0f), 0);
  EXPECT_EQ(atFloat(1.0f), 1065353216);
  EXPECT_EQ(atFloat(-1.0f), -1082130432);
}

// Given u_f = 0.5 (forward), then pitch = -0.5 (nose down), the other axes 0, flag 1.
TEST(AtProtocol, ForwardIsNegativePitch) {
  AtEncoder e;
  EXPECT_EQ(e.pcmd(true, ardroneAxes(Vec4(0.5, 0, 0, 0))), "AT*PCMD=1,1,0,-1090519040,0,0\r");
}
// Given u_s = 0.5 (left), then roll = -0.5 (the AR.Drone's positive roll tilts right).
TEST(AtProtocol, LeftIsNegativeRoll) {
  AtEncoder e;
  EXPECT_EQ(e.pcmd(true, ardroneAxes(Vec4(0, 0.5, 0, 0))), "AT*PCMD=1,1,-1090519040,0,0,0\r");
}
// Given u_z = 0.8 (up), then gaz = 0.8.
TEST(AtProtocol, UpIsPositiveGaz) {
  AtEncoder e;
  EXPECT_EQ(e.pcmd(true, ardroneAxes(Vec4(0, 0, 0.8, 0))), "AT*PCMD=1,1,0,0,1061997773,0\r");
}
// Given u_psi = 0.25 (counter-clockwise), then yaw = -0.25 (positive yaw turns clockwise).
TEST(AtProtocol, CounterClockwiseIsNegativeYaw) {
  AtEncoder e;
  EXPECT_EQ(e.pcmd(true, ardroneAxes(Vec4(0, 0, 0, 0.25))), "AT*PCMD=1,1,0,0,0,-1098907648\r");
}
// All four at once, out of range inputs clamped to [-1, 1], a zero never sent as -0.
TEST(AtProtocol, AllAxesClampedAndNoNegativeZero) {
  AtEncoder e;
  EXPECT_EQ(e.pcmd(true, ardroneAxes(Vec4(-0.8, -0.3, -1.0, 2.0))),
            "AT*PCMD=1,1,1050253722,1061997773,-1082130432,-1082130432\r");
  EXPECT_EQ(e.pcmd(true, ardroneAxes(Vec4(0, 0, 0, 0))), "AT*PCMD=2,1,0,0,0,0\r");
  const ArdroneAxes nan = ardroneAxes(Vec4(std::nan(""), 0, 0, 0));
  EXPECT_EQ(atFloat(nan.pitch), 0);
}
// Hover: flag 0 and every argument 0, whatever the axes; sequence numbers increase by one over
// every kind of command; restart() begins at 1 again.
TEST(AtProtocol, HoverRefWatchdogConfigAndSequence) {
  AtEncoder e;
  EXPECT_EQ(e.pcmd(false, ardroneAxes(Vec4(0.5, 0.5, 0.5, 0.5))), "AT*PCMD=1,0,0,0,0,0\r");
  EXPECT_EQ(e.takeoff(), "AT*REF=2,290718208\r");
  EXPECT_EQ(e.land(), "AT*REF=3,290717696\r");
  EXPECT_EQ(e.emergency(), "AT*REF=4,290717952\r");
  EXPECT_EQ(e.comwdg(), "AT*COMWDG=5\r");
  EXPECT_EQ(e.config("general:navdata_demo", "TRUE"),
            "AT*CONFIG=6,\"general:navdata_demo\",\"TRUE\"\r");
  EXPECT_EQ(e.ftrim(), "AT*FTRIM=7\r");
  EXPECT_EQ(e.lastSeq(), 7u);
  e.restart();
  EXPECT_EQ(e.comwdg(), "AT*COMWDG=1\r");
}
TEST(AtProtocol, AxesRoundTripToModelInputs) {
  const Vec4 u(0.3, -0.6, 0.9, -0.1);
  const Vec4 back = modelInputs(ardroneAxes(u));
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(back[i], u[i], 1e-7);
}

// --- Navdata: datagrams assembled byte by byte from the guide's layout.

struct Bytes {
  std::vector<uint8_t> b;
  void u32(uint32_t v) {
    for (int i = 0; i < 4; ++i) b.push_back(static_cast<uint8_t>(v >> (8 * i)));
  }
  void u16(uint16_t v) {
    b.push_back(static_cast<uint8_t>(v));
    b.push_back(static_cast<uint8_t>(v >> 8));
  }
  void f32(float f) {
    uint32_t v;
    std::memcpy(&v, &f, 4);
    u32(v);
  }
  void checksum() {
    uint32_t sum = 0;
    for (uint8_t x : b) sum += x;
    u16(0xFFFF);
    u16(8);
    u32(sum);
  }
};

// A flying drone at 63 %: header, state (flying | com watchdog), sequence 1234, vision 0; the
// demo option as the drone sends it (148 bytes: 36 we read, the rest zeros here); checksum.
Bytes demoDatagram(uint32_t state = (1u << 0) | (1u << 30), uint32_t seq = 1234) {
  Bytes d;
  d.u32(0x55667788);
  d.u32(state);
  d.u32(seq);
  d.u32(0);
  d.u16(0);
  d.u16(148);
  d.u32(3u << 16);                     // ctrl_state: major 3 = flying
  d.u32(63);                           // battery %
  d.f32(-2500.0f);                     // theta, milli-degrees
  d.f32(1250.0f);                      // phi
  d.f32(90000.0f);                     // psi
  d.u32(static_cast<uint32_t>(1032));  // altitude mm
  d.f32(512.0f);                       // vx mm/s
  d.f32(-256.0f);                      // vy
  d.f32(0.0f);                         // vz
  for (int i = 0; i < 148 - 4 - 36; ++i) d.b.push_back(0);
  d.checksum();
  return d;
}

TEST(Navdata, DemoOptionAndStateBitsParsed) {
  const Bytes d = demoDatagram();
  ASSERT_EQ(d.b.size(), 16u + 148u + 8u);
  Navdata n;
  std::string err;
  ASSERT_TRUE(parseNavdata(d.b.data(), d.b.size(), &n, &err)) << err;
  EXPECT_EQ(n.sequence, 1234u);
  EXPECT_TRUE(n.flying());
  EXPECT_TRUE(n.comWatchdog());
  EXPECT_FALSE(n.lowBattery());
  EXPECT_FALSE(n.emergency());
  ASSERT_TRUE(n.has_demo);
  EXPECT_EQ(n.controlState(), ArdroneControlState::kFlying);
  EXPECT_EQ(n.battery_pct, 63u);
  EXPECT_DOUBLE_EQ(n.theta_deg, -2.5);
  EXPECT_DOUBLE_EQ(n.phi_deg, 1.25);
  EXPECT_DOUBLE_EQ(n.psi_deg, 90.0);
  EXPECT_DOUBLE_EQ(n.altitude_m, 1.032);
  EXPECT_DOUBLE_EQ(n.vx, 0.512);
  EXPECT_DOUBLE_EQ(n.vy, -0.256);
}

TEST(Navdata, LowBatteryAndEmergencyBits) {
  const Bytes d = demoDatagram((1u << 15) | (1u << 31));
  Navdata n;
  std::string err;
  ASSERT_TRUE(parseNavdata(d.b.data(), d.b.size(), &n, &err)) << err;
  EXPECT_TRUE(n.lowBattery());
  EXPECT_TRUE(n.emergency());
  EXPECT_FALSE(n.flying());
}

// Unknown options are skipped by their size; a datagram without the demo option still parses.
TEST(Navdata, OtherOptionsSkippedAndAlternativeHeader) {
  Bytes d;
  d.u32(0x55667789);
  d.u32(0);
  d.u32(7);
  d.u32(0);
  d.u16(16);  // some other option, 12 bytes of payload
  d.u16(16);
  for (int i = 0; i < 12; ++i) d.b.push_back(0xAB);
  d.checksum();
  Navdata n;
  std::string err;
  ASSERT_TRUE(parseNavdata(d.b.data(), d.b.size(), &n, &err)) << err;
  EXPECT_FALSE(n.has_demo);
  EXPECT_EQ(n.sequence, 7u);
}

std::string parseError(const std::vector<uint8_t>& b) {
  Navdata n;
  std::string err;
  EXPECT_FALSE(parseNavdata(b.data(), b.size(), &n, &err));
  return err;
}

TEST(Navdata, ChecksumMismatchIsNamed) {
  Bytes d = demoDatagram();
  d.b[30] ^= 0x01;  // a flipped bit inside the demo option
  EXPECT_NE(parseError(d.b).find("checksum"), std::string::npos) << parseError(d.b);
  EXPECT_NE(parseError(d.b).find("does not match"), std::string::npos);
}

TEST(Navdata, TruncationsAreNamed) {
  const Bytes d = demoDatagram();
  // Shorter than the header.
  EXPECT_EQ(parseError({d.b.begin(), d.b.begin() + 10}),
            "navdata: 10 bytes, shorter than the 16-byte header (truncated)");
  // Cut inside the demo option: its size runs past the end.
  EXPECT_EQ(parseError({d.b.begin(), d.b.begin() + 100}),
            "navdata: option tag 0 at offset 16 claims 148 bytes past the end (truncated)");
  // Cut right after the demo option: the checksum is gone.
  EXPECT_EQ(parseError({d.b.begin(), d.b.begin() + 164}),
            "navdata: no checksum option in 164 bytes (truncated)");
  // Cut inside an option header.
  EXPECT_EQ(parseError({d.b.begin(), d.b.begin() + 166}),
            "navdata: 2 bytes left at offset 164, less than an option header (truncated)");
}

TEST(Navdata, GarbageAndBadSizesAreNamed) {
  Bytes g;
  g.u32(0xDEADBEEF);
  for (int i = 0; i < 20; ++i) g.b.push_back(0);
  EXPECT_EQ(parseError(g.b),
            "navdata: header 0xdeadbeef is not 0x55667788 or 0x55667789 (not navdata)");
  Bytes z;  // an option of size 2 (below its own header) would loop forever if trusted
  z.u32(0x55667788);
  z.u32(0);
  z.u32(1);
  z.u32(0);
  z.u16(5);
  z.u16(2);
  z.u32(0);
  EXPECT_EQ(parseError(z.b),
            "navdata: option tag 5 at offset 16 has size 2, below its 4-byte header");
  Bytes s;  // a demo option too small for its fields
  s.u32(0x55667788);
  s.u32(0);
  s.u32(1);
  s.u32(0);
  s.u16(0);
  s.u16(12);
  s.u32(0);
  s.u32(0);
  s.checksum();
  EXPECT_EQ(parseError(s.b), "navdata: demo option at offset 16 has size 12, needs at least 40");
}

// --- Tello

TEST(Tello, RcMapsAxesScaledAndClamped) {
  EXPECT_EQ(telloRcCommand(telloRc(Vec4(0.5, 0, 0, 0))), "rc 0 50 0 0");    // forward
  EXPECT_EQ(telloRcCommand(telloRc(Vec4(0, 0.5, 0, 0))), "rc -50 0 0 0");   // left = -right
  EXPECT_EQ(telloRcCommand(telloRc(Vec4(0, 0, 0.8, 0))), "rc 0 0 80 0");    // up
  EXPECT_EQ(telloRcCommand(telloRc(Vec4(0, 0, 0, 0.25))), "rc 0 0 0 -25");  // ccw = -clockwise
  EXPECT_EQ(telloRcCommand(telloRc(Vec4(-2, 0.333, -0.005, std::nan("")))), "rc -33 -100 -1 0");
  TelloRc rc;
  std::string err;
  ASSERT_TRUE(parseTelloRc("rc -33 -100 -1 0", &rc, &err)) << err;
  const Vec4 u = modelInputs(rc);
  EXPECT_DOUBLE_EQ(u[0], -1.0);
  EXPECT_DOUBLE_EQ(u[1], 0.33);
  EXPECT_FALSE(parseTelloRc("rc 1 2 3", &rc, &err));
  EXPECT_FALSE(parseTelloRc("rc 1 2 3 101", &rc, &err));
  EXPECT_EQ(err, "tello rc: '101' is not an integer in [-100, 100]");
}

TEST(Tello, StateStringParsedAndFaultsNamed) {
  const std::string s =
      "pitch:1;roll:-2;yaw:-12;vgx:3;vgy:0;vgz:-1;templ:60;temph:62;tof:95;h:80;bat:87;"
      "baro:12.34;time:17;agx:1.00;agy:-3.00;agz:-998.00;\r\n";
  TelloState t;
  std::string err;
  ASSERT_TRUE(parseTelloState(s, &t, &err)) << err;
  EXPECT_EQ(t.yaw_deg, -12);
  EXPECT_EQ(t.h_cm, 80);
  EXPECT_EQ(t.battery_pct, 87);
  EXPECT_EQ(t.tof_cm, 95);
  EXPECT_FALSE(parseTelloState("pitch:1;roll:0;", &t, &err));
  EXPECT_EQ(err, "tello state: yaw: missing");
  std::string bad = s;
  bad.replace(bad.find("bat:87"), 6, "bat:x7");
  EXPECT_FALSE(parseTelloState(bad, &t, &err));
  EXPECT_EQ(err, "tello state: bat: 'x7' is not an integer");
  EXPECT_FALSE(parseTelloState("garbage", &t, &err));
  EXPECT_EQ(err, "tello state: 'garbage' is not key:value");
}

// A Tello's motors from its state strings at 10 Hz: `time` (motor seconds) ticking and h > 0:
// running; `time` still for 2 s and h 0: stopped (it landed by itself); a hover at the take-off
// height (h 0) with `time` ticking, or `time` still in the air, is neither.
TEST(Tello, MotorWatchTellsALandingByItself) {
  constexpr int64_t kMs = 1'000'000;
  TelloMotorWatch w;
  TelloState s;
  s.h_cm = 80;
  s.motor_time_s = 30;
  using V = TelloMotorWatch::Verdict;
  EXPECT_EQ(w.update(s, 0), V::kUnsure);  // one sample tells nothing
  int64_t t = 0;
  for (; t <= 3000; t += 100) {
    s.motor_time_s = 30 + static_cast<int>(t / 1000);
    const V v = w.update(s, t * kMs);
    if (t >= 1000) {
      EXPECT_EQ(v, V::kRunning) << t;  // from the first tick of `time`
    }
  }
  // Touch-down at 3 s: h 0, the counter stops at 33.
  s.h_cm = 0;
  for (; t < 5000; t += 100) EXPECT_EQ(w.update(s, t * kMs), V::kUnsure) << t;
  EXPECT_EQ(w.update(s, 5000 * kMs), V::kStopped);
  // At the take-off height (h 0) with the motors running: not stopped.
  TelloMotorWatch low;
  s.h_cm = 0;
  for (int64_t u = 0; u <= 4000; u += 100) {
    s.motor_time_s = 50 + static_cast<int>(u / 1000);
    EXPECT_NE(low.update(s, u * kMs), V::kStopped) << u;
  }
  // A counter that stands still in the air (h > 0): not stopped either.
  TelloMotorWatch air;
  s.h_cm = 60;
  s.motor_time_s = 7;
  for (int64_t u = 0; u <= 4000; u += 100) EXPECT_EQ(air.update(s, u * kMs), V::kUnsure) << u;
}

// --- Bridge logic on a made-up clock (ms).

constexpr int64_t kMs = 1'000'000;

Telemetry flyingAt(double battery, uint32_t seq) {
  Telemetry t;
  t.flying = FlyingState::kHovering;
  t.battery_pct = battery;
  t.has_sequence = true;
  t.sequence = seq;
  return t;
}

bool hasEvent(const std::vector<BridgeEvent>& ev, const std::string& code) {
  for (const BridgeEvent& e : ev)
    if (e.code == code) return true;
  return false;
}

// Given a hovering drone and a tracking command, it is flown until the watchdog (0.25 s) runs
// out; the first tick after that hovers (flag 0) and says so; a new command tracks again.
TEST(BridgeLogic, WatchdogHoversAfterTheCommandStops) {
  BridgeLogic b(BridgeSettings{});
  b.onTelemetry(flyingAt(80, 1), 0);
  EXPECT_FALSE(b.tick(0).progressive);
  EXPECT_EQ(b.mode(), BridgeMode::kHoverNoCommand);
  ASSERT_TRUE(b.onCommand(Vec4(0.2, 0, 0, 0), 0, 0, 7, 0, 0));
  BridgeOutput o = b.tick(30 * kMs);
  EXPECT_TRUE(o.progressive);
  EXPECT_DOUBLE_EQ(o.u[0], 0.2);
  for (int64_t t = 60; t <= 250; t += 30) b.onTelemetry(flyingAt(80, 2 + t), t * kMs);
  EXPECT_TRUE(b.tick(250 * kMs).progressive);
  b.takeEvents();
  o = b.tick(251 * kMs);
  EXPECT_FALSE(o.progressive);
  EXPECT_EQ(b.mode(), BridgeMode::kHoverWatchdog);
  EXPECT_TRUE(hasEvent(b.takeEvents(), "watchdog"));
  ASSERT_TRUE(b.onCommand(Vec4(0.1, 0, 0, 0), 0, 260 * kMs, 7, 260 * kMs, 260 * kMs));
  EXPECT_TRUE(b.tick(270 * kMs).progressive);
}

// Every mode but tracking (1..5) is hover; NaN inputs, stale stamps and a second manager writer
// are not flown.
TEST(BridgeLogic, NonTrackingModesStaleAndRogueCommandsHover) {
  BridgeLogic b(BridgeSettings{});
  b.onTelemetry(flyingAt(80, 1), 0);
  for (uint8_t mode = 1; mode <= 5; ++mode) {
    ASSERT_TRUE(b.onCommand(Vec4(0.5, 0.5, 0, 0), mode, 0, 7, 0, 0));
    EXPECT_FALSE(b.tick(10 * kMs).progressive) << int(mode);
    EXPECT_EQ(b.mode(), BridgeMode::kHoverMode);
  }
  EXPECT_FALSE(b.onCommand(Vec4(std::nan(""), 0, 0, 0), 0, 0, 7, 20 * kMs, 20 * kMs));
  EXPECT_FALSE(b.onCommand(Vec4(0.1, 0, 0, 0), 0, 0, 7, 20 * kMs, 300 * kMs));        // 0.3 s old
  EXPECT_FALSE(b.onCommand(Vec4(0.1, 0, 0, 0), 0, 20 * kMs, 8, 20 * kMs, 20 * kMs));  // rogue
  EXPECT_EQ(b.commandsIgnored(), 3u);
  EXPECT_FALSE(b.tick(30 * kMs).progressive);
  // The first writer silent for the watchdog: a restarted manager's writer takes over.
  EXPECT_TRUE(b.onCommand(Vec4(0.1, 0, 0, 0), 0, 300 * kMs, 8, 300 * kMs, 300 * kMs));
  EXPECT_TRUE(hasEvent(b.takeEvents(), "manager_changed"));
}

// --takeoff: AT*REF take-off every tick until the drone reports flying; then the fly bit stays
// set. SIGINT (requestLand): AT*REF land every tick, hover meanwhile, grounded once landed.
TEST(BridgeLogic, TakeoffThenLandOnRequest) {
  BridgeSettings s;
  s.takeoff = true;
  BridgeLogic b(s);
  Telemetry t = flyingAt(90, 1);
  t.flying = FlyingState::kLanded;
  b.onTelemetry(t, 0);
  EXPECT_EQ(b.tick(0).ref, BridgeOutput::Ref::kTakeoff);
  EXPECT_EQ(b.mode(), BridgeMode::kTakingOff);
  t.flying = FlyingState::kTakingOff;
  t.sequence = 2;
  b.onTelemetry(t, 10 * kMs);
  EXPECT_EQ(b.tick(10 * kMs).ref, BridgeOutput::Ref::kTakeoff);
  b.onTelemetry(flyingAt(90, 3), 20 * kMs);
  BridgeOutput o = b.tick(20 * kMs);
  EXPECT_EQ(b.mode(), BridgeMode::kHoverNoCommand);
  EXPECT_FALSE(o.progressive);
  b.requestLand("SIGINT", 30 * kMs);
  ASSERT_TRUE(b.onCommand(Vec4(0.5, 0, 0, 0), 0, 30 * kMs, 1, 30 * kMs, 30 * kMs));
  o = b.tick(40 * kMs);
  EXPECT_EQ(o.ref, BridgeOutput::Ref::kLand);
  EXPECT_FALSE(o.progressive);  // landing: tracking commands are not flown
  EXPECT_EQ(b.mode(), BridgeMode::kLanding);
  t.flying = FlyingState::kLanded;
  t.sequence = 4;
  b.onTelemetry(t, 50 * kMs);
  b.tick(50 * kMs);
  EXPECT_EQ(b.mode(), BridgeMode::kGrounded);
}

// Battery at the threshold (or the drone's own flag) lands; a drone that then lands by itself is
// not taken off again.
TEST(BridgeLogic, LowBatteryLands) {
  BridgeSettings s;
  s.low_battery_pct = 20;
  BridgeLogic b(s);
  b.onTelemetry(flyingAt(21, 1), 0);
  EXPECT_EQ(b.tick(0).ref, BridgeOutput::Ref::kNone);
  b.onTelemetry(flyingAt(20, 2), 10 * kMs);
  EXPECT_EQ(b.tick(10 * kMs).ref, BridgeOutput::Ref::kLand);
  EXPECT_TRUE(hasEvent(b.takeEvents(), "landing"));
  BridgeLogic c(s);
  Telemetry t = flyingAt(80, 1);
  t.low_battery = true;
  c.onTelemetry(t, 0);
  EXPECT_TRUE(c.landRequested());
}

// No telemetry for telemetry_timeout: link lost, hover even with tracking commands; telemetry
// again: link ok. A sequence that starts again is a reboot: restart (sequence 1, set-up again).
// Garbage is counted, reported at most once a second.
TEST(BridgeLogic, LinkLossRebootAndGarbage) {
  BridgeLogic b(BridgeSettings{});
  b.onTelemetry(flyingAt(80, 5000), 0);
  ASSERT_TRUE(b.onCommand(Vec4(0.5, 0, 0, 0), 0, 0, 1, 0, 0));
  EXPECT_TRUE(b.tick(10 * kMs).progressive);
  b.takeEvents();  // link_ok, flying_state
  ASSERT_TRUE(b.onCommand(Vec4(0.5, 0, 0, 0), 0, 500 * kMs, 1, 500 * kMs, 500 * kMs));
  EXPECT_FALSE(b.tick(501 * kMs).progressive);
  EXPECT_EQ(b.link(), LinkState::kLost);
  EXPECT_EQ(b.mode(), BridgeMode::kHoverWatchdog);
  {
    // Commands keep coming: the event is the lost link and since when, not a command watchdog.
    const auto ev = b.takeEvents();
    ASSERT_EQ(ev.size(), 1u);
    EXPECT_EQ(ev[0].code, "link_lost");
    EXPECT_EQ(ev[0].text, "no valid telemetry for 0.501 s: hover");
  }
  b.onTelemetry(flyingAt(80, 3), 510 * kMs);
  EXPECT_EQ(b.link(), LinkState::kOk);
  const BridgeOutput o = b.tick(520 * kMs);
  EXPECT_TRUE(o.restart);
  EXPECT_TRUE(o.progressive);
  {
    const auto ev = b.takeEvents();
    EXPECT_TRUE(hasEvent(ev, "drone_rebooted"));
    EXPECT_TRUE(hasEvent(ev, "tracking"));
    for (const BridgeEvent& e : ev)
      if (e.code == "tracking") {
        EXPECT_EQ(e.text, "telemetry link ok: tracking");
      }
  }
  for (int i = 0; i < 50; ++i) b.onBadTelemetry("navdata: garbage", (600 + i) * kMs);
  EXPECT_EQ(b.badTelemetry(), 50u);
  const auto ev = b.takeEvents();
  EXPECT_EQ(ev.size(), 1u);
  EXPECT_TRUE(hasEvent(ev, "bad_telemetry"));
}

// Airborne and no command for land_after (the manager is gone): land, and stay down.
TEST(BridgeLogic, LongCommandSilenceLands) {
  BridgeSettings s;
  s.land_after_s = 2.0;
  BridgeLogic b(s);
  b.onTelemetry(flyingAt(80, 1), 0);
  ASSERT_TRUE(b.onCommand(Vec4(0.2, 0, 0, 0), 0, 0, 1, 0, 0));
  EXPECT_EQ(b.tick(1000 * kMs).ref, BridgeOutput::Ref::kNone);
  EXPECT_EQ(b.mode(), BridgeMode::kHoverWatchdog);
  b.onTelemetry(flyingAt(80, 2), 1900 * kMs);
  EXPECT_EQ(b.tick(2000 * kMs).ref, BridgeOutput::Ref::kNone);
  EXPECT_EQ(b.tick(2001 * kMs).ref, BridgeOutput::Ref::kLand);
  EXPECT_TRUE(b.landRequested());
  ASSERT_TRUE(b.onCommand(Vec4(0.2, 0, 0, 0), 0, 2010 * kMs, 1, 2010 * kMs, 2010 * kMs));
  EXPECT_EQ(b.tick(2020 * kMs).ref, BridgeOutput::Ref::kLand);  // no take-off by itself
}

// A drone never heard (no navdata at all): tracking commands are not flown, and after the
// telemetry timeout the bridge says so once.
TEST(BridgeLogic, NoTelemetryHovers) {
  BridgeLogic b(BridgeSettings{});
  ASSERT_TRUE(b.onCommand(Vec4(0.5, 0, 0, 0), 0, 0, 1, 0, 0));
  EXPECT_FALSE(b.tick(0).progressive);
  EXPECT_FALSE(b.tick(400 * kMs).progressive);
  EXPECT_FALSE(hasEvent(b.takeEvents(), "no_telemetry"));
  ASSERT_TRUE(b.onCommand(Vec4(0.5, 0, 0, 0), 0, 500 * kMs, 1, 500 * kMs, 500 * kMs));
  EXPECT_FALSE(b.tick(501 * kMs).progressive);
  EXPECT_EQ(b.link(), LinkState::kWaiting);
  EXPECT_TRUE(hasEvent(b.takeEvents(), "no_telemetry"));
  b.onTelemetry(flyingAt(80, 1), 510 * kMs);
  EXPECT_TRUE(b.tick(520 * kMs).progressive);
}

// The drone's own command-gap flag asks for AT*COMWDG once.
TEST(BridgeLogic, ComWatchdogFlagResetOnce) {
  BridgeLogic b(BridgeSettings{});
  Telemetry t = flyingAt(80, 1);
  t.com_watchdog = true;
  b.onTelemetry(t, 0);
  EXPECT_TRUE(b.tick(0).comwdg);
  EXPECT_FALSE(b.tick(30 * kMs).comwdg);
}

// --- Mocap filter

MocapPose poseAt(int64_t stamp, const Vec3& p, double yaw = 0.0) {
  MocapPose m;
  m.stamp_ns = stamp;
  m.position = p;
  m.qw = std::cos(yaw / 2);
  m.qz = std::sin(yaw / 2);
  return m;
}

// Given a body moving at a constant 1 m/s along world y with yaw 90 degrees, then after the
// warm-up the state is published with vx = 1 (forward is world y), vy = 0: the body frame.
TEST(MocapFilter, ConstantVelocityInTheBodyFrame) {
  MocapFilter f(MocapSettings{});
  Vec6 x;
  std::string why, text;
  int states = 0;
  for (int k = 0; k < 50; ++k) {
    const auto v = f.add(poseAt(k * 10 * kMs, Vec3(0, 0.01 * k, 1), M_PI / 2), &x, &why, &text);
    if (k < 2) {
      EXPECT_EQ(v, MocapFilter::Verdict::kWarmingUp);
    }
    states += v == MocapFilter::Verdict::kState;
  }
  EXPECT_EQ(states, 48);
  EXPECT_NEAR(x[3], M_PI / 2, 1e-12);
  EXPECT_NEAR(x[4], 1.0, 1e-9);
  EXPECT_NEAR(x[5], 0.0, 1e-9);
}

// A single jump is rejected (pose_jump) and the next sane pose is used; a lost stream is
// reported once, the next pose warms up again; a wrong body, NaN and an old stamp are rejected.
TEST(MocapFilter, JumpsLossWrongBodyAreRejected) {
  MocapSettings s;
  s.body = "ardrone1";
  MocapFilter f(s);
  Vec6 x;
  std::string why, text;
  auto add = [&](int64_t t_ms, const Vec3& p, const char* body = "ardrone1") {
    MocapPose m = poseAt(t_ms * kMs, p);
    m.body = body;
    return f.add(m, &x, &why, &text);
  };
  for (int k = 0; k < 5; ++k) add(k * 10, Vec3(0, 0, 1));
  EXPECT_TRUE(f.tracking());
  EXPECT_EQ(add(50, Vec3(1.0, 0, 1)), MocapFilter::Verdict::kRejected);
  EXPECT_EQ(why, "pose_jump");
  EXPECT_EQ(add(60, Vec3(0, 0, 1)), MocapFilter::Verdict::kState);
  EXPECT_EQ(add(70, Vec3(0, 0, 1), "ardrone2"), MocapFilter::Verdict::kRejected);
  EXPECT_EQ(why, "wrong_body");
  EXPECT_EQ(add(70, Vec3(std::nan(""), 0, 1)), MocapFilter::Verdict::kRejected);
  EXPECT_EQ(why, "bad_pose");
  EXPECT_EQ(add(60, Vec3(0, 0, 1)), MocapFilter::Verdict::kRejected);
  EXPECT_EQ(why, "old_pose");
  EXPECT_FALSE(f.checkLost(150 * kMs, &text));
  EXPECT_TRUE(f.checkLost(161 * kMs, &text));
  EXPECT_FALSE(f.checkLost(200 * kMs, &text));  // once per loss
  EXPECT_FALSE(f.tracking());
  EXPECT_EQ(add(300, Vec3(0.5, 0, 1)), MocapFilter::Verdict::kWarmingUp);
  EXPECT_EQ(add(310, Vec3(0.5, 0, 1)), MocapFilter::Verdict::kWarmingUp);
  EXPECT_EQ(add(320, Vec3(0.5, 0, 1)), MocapFilter::Verdict::kState);
  // A body consistently elsewhere (re-acquired markers) restarts the filter there.
  EXPECT_EQ(add(330, Vec3(2, 0, 1)), MocapFilter::Verdict::kRejected);
  EXPECT_EQ(add(340, Vec3(2, 0, 1)), MocapFilter::Verdict::kRejected);
  EXPECT_EQ(add(350, Vec3(2, 0, 1)), MocapFilter::Verdict::kWarmingUp);
}

// The paper's square flown by the simulated plant (fleet/plant.hpp, the AR.Drone's parameters)
// under a saturated proportional controller (the MPC's motion without its solver: speeds up to
// ~1 m/s, the turns' accelerations), seen by a mocap at 100 Hz with Gaussian position noise (the
// simulator's noise model, StateNoise). Returns, for the filter, the body-frame velocity error's
// rms at lag 0 and the lag [s] (the shift of the true velocity that fits the estimate best).
struct FilterScore {
  double rms = 0, lag = 0;
};
FilterScore scoreFilter(const MocapSettings& s, double noise, unsigned seed) {
  VelocityDroneParams model;  // the AR.Drone defaults (paper section II)
  SimulatedDrone plant(model, 0.0, 0.0, (Vec6() << -1, 1, 1, 0, 0, 0).finished());
  const Vec3 corners[] = {{-1, -1, 1}, {1, -1, 1}, {1, 1, 1}, {1, -1, 1}, {0, 0, 1}};
  StateNoise pos_noise((Vec6() << noise, noise, noise, 0, 0, 0).finished(), seed);
  MocapFilter f(s);
  std::vector<Eigen::Vector2d> est, truth;
  const double dt = 0.01;
  for (int k = 0; k < 2500; ++k) {
    const Vec6 x = plant.state();
    const Vec3 goal = corners[std::min(4, k / 500)];
    // Body-frame proportional command on the position error, saturated like the MPC's bounds.
    const double ex = goal[0] - x[0], ey = goal[1] - x[1];
    const double c = std::cos(x[3]), sn = std::sin(x[3]);
    const double ef = c * ex + sn * ey, es = -sn * ex + c * ey;
    Vec4 u(std::clamp(0.8 * ef - 0.9 * x[4], -1.0, 1.0),
           std::clamp(0.8 * es - 0.9 * x[5], -1.0, 1.0), std::clamp(goal[2] - x[2], -1.0, 1.0),
           std::clamp(0.3 - x[3], -1.0, 1.0));
    const Vec6 m = pos_noise.apply(x);
    MocapPose p = poseAt(static_cast<int64_t>(k) * 10 * kMs, m.head<3>(), x[3]);
    Vec6 state;
    std::string why, text;
    if (f.add(p, &state, &why, &text) == MocapFilter::Verdict::kState && k > 50) {
      est.emplace_back(state[4], state[5]);
      truth.emplace_back(x[4], x[5]);
    }
    plant.step(u, dt);
  }
  FilterScore out;
  double best = 1e9;
  for (int shift = 0; shift <= 30; ++shift) {
    double sum = 0;
    int n = 0;
    for (std::size_t i = shift; i < est.size(); ++i, ++n)
      sum += (est[i] - truth[i - shift]).squaredNorm();
    const double rms = std::sqrt(sum / n);
    if (shift == 0) out.rms = rms;
    if (rms < best) {
      best = rms;
      out.lag = shift * dt;
    }
  }
  return out;
}

// Given 1 mm of position noise at 100 Hz (a motion-capture system's figure; the simulator's noise
// model), when the alpha-beta gains are swept, then the defaults (alpha 0.2, beta 0.08) are among
// the best (rms within 10 % of the grid's best), their velocity error is below 0.03 m/s rms with
// a lag of at most 30 ms, and plain finite differences (alpha = 1, beta = 1: the raw difference)
// are several times worse. The grid is printed (docs/driver-guide.md quotes it).
TEST(MocapFilter, TunedGainsOnTheSquare) {
  const double noise = 0.001;
  double best = 1e9;
  for (double a : {0.2, 0.35, 0.5, 0.7}) {
    for (double b : {0.02, 0.05, 0.08, 0.12, 0.2}) {
      MocapSettings s;
      s.alpha = a;
      s.beta = b;
      const FilterScore f = scoreFilter(s, noise, 7);
      best = std::min(best, f.rms);
      std::printf("alpha %.2f beta %.2f: velocity error rms %.4f m/s, lag %.2f s\n", a, b, f.rms,
                  f.lag);
    }
  }
  const FilterScore d = scoreFilter(MocapSettings{}, noise, 7);
  MocapSettings raw;
  raw.alpha = 1.0;
  raw.beta = 1.0;
  const FilterScore fd = scoreFilter(raw, noise, 7);
  std::printf("defaults: rms %.4f m/s, lag %.2f s; finite differences: rms %.4f m/s\n", d.rms,
              d.lag, fd.rms);
  EXPECT_LT(d.rms, 1.1 * best);
  EXPECT_LT(d.rms, 0.03);
  EXPECT_LE(d.lag, 0.03 + 1e-9);
  EXPECT_GT(fd.rms, 3 * d.rms);
  // Five times the noise: still usable (the default does not blow up with a noisier system).
  EXPECT_LT(scoreFilter(MocapSettings{}, 5 * noise, 8).rms, 0.1);
}

}  // namespace
}  // namespace fleetmpc::bridge
