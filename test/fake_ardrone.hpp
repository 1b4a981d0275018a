#pragma once
// A fake AR.Drone 2.0 on loopback for the bridge tests: UDP endpoints that parse what a bridge
// sends (AT*PCMD, AT*REF, AT*COMWDG, AT*CONFIG with the drone's sequence rules), fly the
// simulated plant (fleet/plant.hpp) with the commands mapped back to the model's inputs, answer
// navdata (demo + checksum, the developer guide's layout) and publish the true pose plus noise as
// a ROS 2 PoseStamped (what a mocap node would; fake_drone.hpp). Fault knobs for the protocol
// fault tests.
#include <netinet/in.h>

#include <atomic>
#include <cmath>
#include <cstring>
#include <mutex>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "at_protocol.hpp"
#include "fake_drone.hpp"
#include "navdata.hpp"
#include "udp.hpp"

namespace fleetmpc::e2e {

class FakeArdrone : public FakePlant {
 public:
  struct Options {
    int drone_id = 0;
    int domain = 0;
    VelocityDroneParams model;
    Vec6 initial = Vec6::Zero();
    bool flying = true;
    double hover_tau = 0.5;  // failsafe.hover_time_constant: the same hover as the simulator's
    double battery = 80.0;
    double pose_noise = 0.001;  // [m] mocap position noise (std)
    std::string ros_prefix = "drone";
    std::string body;                 // PoseStamped frame_id
    service::SecurityFiles security;  // the pose publisher's identity (secured fleets)
  };
  struct PcmdRow {
    int64_t mono_ns;
    bool progressive;
  };
  enum class Navdata { kNormal, kMute, kGarbage };

  explicit FakeArdrone(const Options& o)
      : FakePlant(setup(o)), o_(o), at_("127.0.0.1", 0), nav_("127.0.0.1", 0) {
    airborne_ = o.flying;
  }
  ~FakeArdrone() override { stop(); }
  int atPort() const { return at_.port(); }
  int navdataPort() const { return nav_.port(); }
  // Fault knobs.
  std::atomic<Navdata> navdata{Navdata::kNormal};
  std::atomic<bool> deaf{false};  // ignores every AT datagram (stopped answering)
  std::atomic<double> battery{80.0};
  void reboot() { reboot_ = true; }

  std::vector<PcmdRow> pcmds() {
    std::lock_guard<std::mutex> l(m_);
    return pcmds_;
  }
  int refs_takeoff = 0, refs_land = 0, comwdgs = 0, ignored_seq = 0;
  bool landed() const { return !airborne_; }

 private:
  static Setup setup(const Options& o) {
    Setup s;
    s.domain = o.domain;
    s.drone_id = o.drone_id;
    s.model = o.model;
    s.initial = o.initial;
    s.pose_noise = o.pose_noise;
    s.ros_prefix = o.ros_prefix;
    s.frame_id = o.body;
    s.seed = 42;
    s.security = o.security;
    return s;
  }
  void begin(int64_t t) override { next_nav_ = last_pcmd_ = t; }
  void step(int64_t t, double dt) override {
    receiveAt(t, &last_pcmd_);
    receiveNavTrigger();
    if (reboot_) {
      reboot_ = false;  // down it goes; counters and set-up forgotten
      airborne_ = false;
      Vec6 x = plant_.state();
      x[2] = 0.0;
      x[4] = x[5] = 0.0;
      plant_.setState(x);
      nav_seq_ = 0;
      last_seq_ = 0;
      has_client_ = false;
    }
    // Integrate one step with what the drone does now.
    com_wd_ = t - last_pcmd_ > 50'000'000;  // 50 ms without a command (NOTES.md)
    if (t - last_pcmd_ > 2'000'000'000LL && airborne_) landing_ = true;  // link lost: it lands
    Vec6 x = plant_.state();
    if (taking_off_) {
      x[2] += 0.5 * dt;
      plant_.setState(x);
      if (x[2] >= 1.0) taking_off_ = false;
    } else if (landing_) {
      x[2] = std::max(0.0, x[2] - 0.5 * dt);
      x[4] = x[5] = 0.0;
      plant_.setState(x);
      if (x[2] <= 0.0) landing_ = airborne_ = false;
    } else if (airborne_) {
      hovering_ = !progressive_ || com_wd_;
      if (hovering_) {
        plant_.stepHover(o_.hover_tau, dt);
      } else {
        plant_.step(u_, dt);
      }
    }
    if (t >= next_nav_) {
      sendNavdata();
      next_nav_ += 66'000'000;  // demo navdata at ~15 Hz
    }
  }
  void receiveAt(int64_t now, int64_t* last_pcmd) {
    uint8_t buf[2048];
    for (long n; (n = at_.receive(buf, sizeof buf - 1, 0, nullptr)) > 0;) {
      if (deaf) continue;
      std::string text(reinterpret_cast<char*>(buf), n);
      std::stringstream ss(text);
      std::string cmd;
      while (std::getline(ss, cmd, '\r')) {
        if (cmd.empty()) continue;
        const std::size_t eq = cmd.find('=');
        if (eq == std::string::npos) continue;
        const std::string name = cmd.substr(0, eq);
        std::vector<std::string> args;
        std::stringstream as(cmd.substr(eq + 1));
        for (std::string a; std::getline(as, a, ',');) args.push_back(a);
        const unsigned long seq = std::stoul(args.at(0));
        if (seq == 1) last_seq_ = 0;  // 1 resets the drone's counter
        if (seq <= last_seq_) {
          ++ignored_seq;
          continue;
        }
        last_seq_ = seq;
        if (name == "AT*PCMD") {
          const int flag = std::stoi(args.at(1));
          bridge::ArdroneAxes a;
          auto f = [&](int i) {
            const int32_t v = static_cast<int32_t>(std::stol(args.at(i)));
            float x;
            std::memcpy(&x, &v, 4);
            return x;
          };
          a.roll = f(2);
          a.pitch = f(3);
          a.gaz = f(4);
          a.yaw = f(5);
          progressive_ = (flag & 1) != 0;
          u_ = bridge::modelInputs(a);
          *last_pcmd = now;
          std::lock_guard<std::mutex> l(m_);
          pcmds_.push_back({service::monotonicNs(), progressive_});
        } else if (name == "AT*REF") {
          const long v = std::stol(args.at(1));
          if (v & (1 << 9)) {
            ++refs_takeoff;
            if (!airborne_) airborne_ = taking_off_ = true;
          } else {
            ++refs_land;
            if (airborne_ && !landing_) landing_ = true;
          }
        } else if (name == "AT*COMWDG") {
          ++comwdgs;
        }
      }
    }
  }

  void receiveNavTrigger() {
    uint8_t buf[64];
    sockaddr_in from{};
    while (nav_.receive(buf, sizeof buf, 0, &from) > 0) {
      client_ = from;
      has_client_ = true;
    }
  }

  static void put32(std::vector<uint8_t>& b, uint32_t v) {
    for (int i = 0; i < 4; ++i) b.push_back(static_cast<uint8_t>(v >> (8 * i)));
  }
  static void putf(std::vector<uint8_t>& b, float f) {
    uint32_t v;
    std::memcpy(&v, &f, 4);
    put32(b, v);
  }

  void sendNavdata() {
    if (!has_client_ || navdata == Navdata::kMute) return;
    std::string err;
    if (navdata == Navdata::kGarbage) {
      const char junk[] = "\x12\x34garbage, not navdata";
      nav_.sendTo(client_, junk, sizeof junk, &err);
      return;
    }
    const Vec6 x = plant_.state();
    const double bat = battery;
    uint32_t state = 0;
    if (airborne_) state |= bridge::kStateFlying;
    if (bat < 10) state |= bridge::kStateLowBattery;  // the drone's own flag: below 10 % here
    if (com_wd_) state |= bridge::kStateComWatchdog;
    uint16_t major = 2;
    if (taking_off_)
      major = 6;
    else if (landing_)
      major = 8;
    else if (airborne_)
      major = hovering_ ? 4 : 3;
    std::vector<uint8_t> b;
    put32(b, bridge::kNavdataHeader);
    put32(b, state);
    put32(b, ++nav_seq_);
    put32(b, 0);
    b.push_back(0);
    b.push_back(0);
    b.push_back(148);
    b.push_back(0);
    put32(b, static_cast<uint32_t>(major) << 16);
    put32(b, static_cast<uint32_t>(bat));
    putf(b, 0.0f);
    putf(b, 0.0f);
    putf(b, static_cast<float>(-x[3] * 180.0 / M_PI * 1000.0));  // psi clockwise, milli-degrees
    put32(b, static_cast<uint32_t>(static_cast<int32_t>(x[2] * 1000)));
    putf(b, static_cast<float>(x[4] * 1000));
    putf(b, static_cast<float>(-x[5] * 1000));
    putf(b, 0.0f);
    b.resize(16 + 148, 0);
    const uint32_t sum = bridge::navdataChecksum(b.data(), b.size());
    b.push_back(0xFF);
    b.push_back(0xFF);
    b.push_back(8);
    b.push_back(0);
    put32(b, sum);
    nav_.sendTo(client_, b.data(), b.size(), &err);
  }

  Options o_;
  bridge::UdpSocket at_, nav_;
  std::atomic<bool> reboot_{false};
  std::vector<PcmdRow> pcmds_;
  int64_t next_nav_ = 0, last_pcmd_ = 0;
  unsigned long last_seq_ = 0;
  uint32_t nav_seq_ = 5000;
  bool has_client_ = false;
  sockaddr_in client_{};
  bool airborne_ = false, taking_off_ = false, landing_ = false;
  bool progressive_ = false, com_wd_ = false;
  Vec4 u_ = Vec4::Zero();
};

}  // namespace fleetmpc::e2e
