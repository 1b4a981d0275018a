#pragma once
// A fake Tello (SDK 2.0) on loopback for the bridge tests: a UDP command endpoint that answers
// "command", "takeoff" and "land" with "ok" and takes "rc a b c d" (no answer), flies the
// simulated plant (fleet/plant.hpp) with rc mapped back to the model's inputs (rc 0 0 0 0: its
// position hold, the simulator's hover), sends the state string at 10 Hz to the bridge's state
// port and publishes the true pose plus noise as ROS 2 PoseStamped (the mocap's input;
// fake_drone.hpp). Without
// a command for command_timeout_s (15 s, the SDK's) it lands by itself; `time` in the state
// string counts its motors' seconds, h is 0 on the floor.
#include <atomic>
#include <cmath>
#include <string>

#include "fake_drone.hpp"
#include "tello.hpp"
#include "udp.hpp"

namespace fleetmpc::e2e {

class FakeTello : public FakePlant {
 public:
  struct Options {
    int drone_id = 0;
    int domain = 0;
    VelocityDroneParams model;
    Vec6 initial = Vec6::Zero();
    double hover_tau = 0.5;
    double pose_noise = 0.001;
    int state_port = 0;  // the bridge's --state-port
    // The Tello lands after 15 s without a command (NOTES.md); a test may shorten it.
    double command_timeout_s = 15.0;
  };
  explicit FakeTello(const Options& o)
      : FakePlant(setup(o)),
        o_(o),
        cmd_("127.0.0.1", 0),
        state_to_(bridge::ipv4Address("127.0.0.1", o.state_port, "state port")) {}
  ~FakeTello() override { stop(); }
  int commandPort() const { return cmd_.port(); }
  std::atomic<int> rc_count{0}, zero_rc{0}, lands{0}, bad_rc{0};
  std::atomic<bool> sdk{false}, airborne{true};
  // Fault knobs: deaf ignores every command (the link towards the Tello lost, its state still
  // heard); mute sends no state string.
  std::atomic<bool> deaf{false}, mute{false};
  std::atomic<int> self_landings{0};

 private:
  static Setup setup(const Options& o) {
    Setup s;
    s.domain = o.domain;
    s.drone_id = o.drone_id;
    s.model = o.model;
    s.initial = o.initial;
    s.pose_noise = o.pose_noise;
    s.seed = 43;
    return s;
  }
  void begin(int64_t t) override { next_state_ = last_command_ns_ = t; }
  void step(int64_t t, double dt) override {
    receive(t);
    if (airborne && !landing_ && t - last_command_ns_ > o_.command_timeout_s * 1e9) {
      landing_ = self_landing_ = true;  // its own failsafe: down, no answer to anyone
      ++self_landings;
    }
    if (airborne) motor_time_s_ += dt;  // the state's `time`: seconds the motors ran
    if (landing_) {
      Vec6 x = plant_.state();
      x[2] = std::max(0.0, x[2] - 0.5 * dt);
      x[4] = x[5] = 0.0;
      plant_.setState(x);
      if (x[2] <= 0.0) {
        landing_ = false;
        airborne = false;
        std::string err;
        if (!self_landing_) cmd_.sendTo(reply_to_, "ok", &err);  // the answer to land, once down
        self_landing_ = false;
      }
    } else if (airborne) {
      hovering_ = u_.isZero();
      if (hovering_) {
        plant_.stepHover(o_.hover_tau, dt);
      } else {
        plant_.step(u_, dt);
      }
    }
    if (t >= next_state_) {
      sendState();
      next_state_ += 100'000'000;
    }
  }
  void receive(int64_t now) {
    uint8_t buf[256];
    sockaddr_in from{};
    for (long n; (n = cmd_.receive(buf, sizeof buf, 0, &from)) > 0;) {
      if (deaf) continue;
      last_command_ns_ = now;
      const std::string text(reinterpret_cast<char*>(buf), n);
      std::string err;
      reply_to_ = from;
      if (text == "command") {
        sdk = true;
        cmd_.sendTo(from, "ok", &err);
      } else if (text == "takeoff") {
        airborne = true;
        cmd_.sendTo(from, "ok", &err);
      } else if (text == "land") {
        ++lands;
        if (airborne && !landing_) landing_ = true;
      } else {
        bridge::TelloRc rc;
        if (!sdk || !bridge::parseTelloRc(text, &rc, &err)) {
          ++bad_rc;
          continue;
        }
        ++rc_count;
        if (rc.a == 0 && rc.b == 0 && rc.c == 0 && rc.d == 0) ++zero_rc;
        u_ = bridge::modelInputs(rc);
      }
    }
  }
  void sendState() {
    if (mute) return;
    const Vec6 x = plant_.state();
    const double c = std::cos(x[3]), s = std::sin(x[3]);
    char text[256];
    std::snprintf(text, sizeof text,
                  "pitch:0;roll:0;yaw:%d;vgx:%d;vgy:%d;vgz:0;templ:60;temph:62;tof:%d;h:%d;"
                  "bat:80;baro:0.00;time:%d;agx:0.00;agy:0.00;agz:-1000.00;\r\n",
                  static_cast<int>(std::lround(-x[3] * 180 / M_PI)),
                  static_cast<int>(std::lround((c * x[4] - s * x[5]) * 10)),
                  static_cast<int>(std::lround((s * x[4] + c * x[5]) * 10)),
                  static_cast<int>(std::lround(x[2] * 100 + 10)),
                  static_cast<int>(std::lround(x[2] * 100)), static_cast<int>(motor_time_s_));
    std::string err;
    cmd_.sendTo(state_to_, text, &err);
  }
  Options o_;
  bridge::UdpSocket cmd_;
  sockaddr_in state_to_, reply_to_{};
  int64_t next_state_ = 0;
  bool landing_ = false, self_landing_ = false;
  int64_t last_command_ns_ = 0;
  double motor_time_s_ = 10.0;
  Vec4 u_ = Vec4::Zero();
};

}  // namespace fleetmpc::e2e
