// Bridges end to end on loopback (label bridge): `fleetmpc serve` + `fleetmpc mocap` +
// `fleetmpc bridge ardrone` + a fake AR.Drone (fake_ardrone.hpp) in this process. DDS domains
// 180-189, one per test.
#include <gtest/gtest.h>

#include <filesystem>

#include "e2e_support.hpp"
#include "fake_ardrone.hpp"
#include "service_config.hpp"

namespace fleetmpc::e2e {
namespace {

namespace fs = std::filesystem;

class BridgeE2E : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("fleetmpc_bridge_" +
            std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    for (auto& p : procs_) p->stop();
  }
  Process& start(const std::string& name, std::vector<std::string> args) {
    args.insert(args.begin(), kCli);
    procs_.push_back(std::make_unique<Process>(args, (dir_ / (name + ".log")).string()));
    return *procs_.back();
  }
  FakeArdrone::Options fakeOptions(int domain) {
    const service::FleetConfig c = service::loadFleetConfig(kFleet);
    FakeArdrone::Options o;
    o.domain = domain;
    o.drone_id = 0;
    o.model = c.scenario.drones.front().model;
    o.initial = c.scenario.drones.front().initial_state;
    o.hover_tau = c.scenario.failsafe.hover_time_constant;
    return o;
  }
  std::vector<std::string> bridgeArgs(const FakeArdrone& f, const std::string& domain) {
    return {"bridge",         "ardrone",
            "--drone",        "0",
            "--ip",           "127.0.0.1",
            "--at-port",      std::to_string(f.atPort()),
            "--navdata-port", std::to_string(f.navdataPort()),
            "--config",       kFleet,
            "--domain",       domain};
  }
  const std::string kFleet = kConfig + "/fleet_paper_square.yaml";
  fs::path dir_;
  std::vector<std::unique_ptr<Process>> procs_;
};

// Reads DroneHealth samples (source bridge or mocap) and keeps their events.
struct HealthReader {
  explicit HealthReader(const FleetTopics& t)
      : reader(service::makeHealthEndpoint(t.participant, t.health, service::Role::kReader)) {}
  Entity reader;
  std::vector<std::pair<int, std::string>> events;  // (source, code)
  fleetmpc_msg_DroneHealth last{};
  bool any = false;
  void poll() {
    void* samples[8] = {nullptr};
    dds_sample_info_t infos[8];
    for (int n; (n = dds_take(reader, samples, infos, 8, 8)) > 0;) {
      for (int i = 0; i < n; ++i) {
        if (!infos[i].valid_data) continue;
        const auto& h = *static_cast<const fleetmpc_msg_DroneHealth*>(samples[i]);
        for (uint32_t k = 0; k < h.events._length; ++k)
          events.push_back({h.source, h.events._buffer[k].code});
        if (h.source == fleetmpc_msg_HEALTH_SOURCE_BRIDGE) {
          last.flying = h.flying;
          last.link = h.link;
          last.bridge_mode = h.bridge_mode;
          last.battery_pct = h.battery_pct;
          any = true;
        }
      }
      dds_return_loan(reader, samples, n);
    }
  }
  bool has(int source, const std::string& code) const {
    for (const auto& e : events)
      if (e.first == source && e.second == code) return true;
    return false;
  }
  template <class Pred>
  bool waitFor(Pred pred, double timeout_s) {
    const int64_t end = monotonicNs() + static_cast<int64_t>(timeout_s * 1e9);
    while (monotonicNs() < end) {
      poll();
      if (pred(*this)) return true;
      dds_sleepfor(DDS_MSECS(20));
    }
    return false;
  }
};

Vec6 truthAt(const std::vector<FakeArdrone::TruthRow>& rows, int64_t wall) {
  auto it =
      std::lower_bound(rows.begin(), rows.end(), wall,
                       [](const FakeArdrone::TruthRow& r, int64_t t) { return r.wall_ns < t; });
  if (it == rows.begin()) return it->x;
  if (it == rows.end()) return rows.back().x;
  const auto& b = *it;
  const auto& a = *(it - 1);
  const double s = double(wall - a.wall_ns) / double(b.wall_ns - a.wall_ns);
  return a.x + s * (b.x - a.x);
}

// Given the paper's square flown by serve + mocap + bridge + a fake AR.Drone in real time (the
// mission's t0 put just before a manager update, so that the target switches fall on the same
// update as in `run`), when the flight ends, then the fake's true position is within 10 cm of
// `fleetmpc run config/paper_square.yaml` at every update of the run. The gap is the real loop's
// delay (mocap filter, DDS, the bridge's UDP, the drone's 5 ms step) that `run` does not have.
TEST_F(BridgeE2E, ArdronePaperSquareMatchesRun) {
  const std::string domain = "180";
  Process& run = start("run", {"run", kConfig + "/paper_square.yaml", "--out",
                               (dir_ / "run").string(), "--no-plots", "--quiet"});
  ASSERT_EQ(run.wait(60), 0) << run.log();
  FakeArdrone fake(fakeOptions(180));
  fake.start();
  Peer peer(180);
  Process& serve = start("serve", {"serve", "--config", kFleet, "--domain", domain, "--duration",
                                   "60", "--no-journal"});
  start("mocap", {"mocap", "--config", kFleet, "--domain", domain, "--duration", "60"});
  Process& bridge = start("bridge", bridgeArgs(fake, domain));
  int64_t stamp = 0;
  ASSERT_TRUE(peer.waitForStatus(
      [&](const fleetmpc_msg_FleetStatus& st) {
        const auto* e = entryFor(st, 0);
        stamp = st.stamp_ns;
        return e && e->mode == fleetmpc_msg_MODE_TRACKING;
      },
      20))
      << serve.log() << bridge.log();
  // t0: 2 ms before a manager update about 2 s from now.
  const int64_t period = 100'000'000;
  int64_t t0 = stamp - 2'000'000;
  while (t0 < service::wallNs() + 2'000'000'000LL) t0 += period;
  char t0s[32];
  std::snprintf(t0s, sizeof t0s, "%.6f", t0 * 1e-9);
  Process& mission = start("mission", {"mission", kConfig + "/missions/paper_square.yaml",
                                       "--domain", domain, "--t0", t0s, "--duration", "40"});
  const int64_t end = t0 + 35'500'000'000LL;
  while (service::wallNs() < end) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  mission.stop();
  fake.stop();
  const auto truth = fake.truth();
  const auto expected = readTrajectory(dir_ / "run" / "trajectory.csv");
  ASSERT_EQ(expected.size(), 350u);
  double worst = 0.0, sum2 = 0.0;
  long worst_t = 0;
  for (const auto& [key, e] : expected) {
    const Vec6 x = truthAt(truth, t0 + 2'000'000 + key.first * 1'000'000LL);
    const double d = std::hypot(x[0] - e.x, x[1] - e.y, x[2] - e.z);
    sum2 += d * d;
    if (d > worst) {
      worst = d;
      worst_t = key.first;
    }
  }
  std::printf("bridge closed loop vs run: worst %.3f m at t = %.1f s, rms %.3f m\n", worst,
              worst_t * 1e-3, std::sqrt(sum2 / expected.size()));
  EXPECT_LT(worst, 0.10) << bridge.log();
  EXPECT_EQ(fake.ignored_seq, 0) << "every AT command had a new sequence number";
}

}  // namespace
}  // namespace fleetmpc::e2e
