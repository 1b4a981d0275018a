// Bridges end to end on loopback (label bridge): `fleetmpc serve` + `fleetmpc mocap` +
// `fleetmpc bridge ardrone` + a fake AR.Drone (fake_ardrone.hpp) in this process. DDS domains
// 180-189, 198, 199 and 201, one per test.
#include <gtest/gtest.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <sstream>

#include "e2e_support.hpp"
#include "fake_ardrone.hpp"
#include "fake_tello.hpp"
#include "service_config.hpp"
#include "tello.hpp"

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
    o.model = c.scenario.drones.front().model.velocity();
    o.initial = c.scenario.drones.front().initial_state;
    o.hover_tau = c.scenario.failsafe.hover_time_constant;
    return o;
  }
  // The fake Tello with the same plant, and a free port for the bridge's state socket.
  FakeTello::Options telloOptions(int domain) {
    const FakeArdrone::Options a = fakeOptions(domain);
    FakeTello::Options o;
    o.domain = domain;
    o.model = a.model;
    o.initial = a.initial;
    o.hover_tau = a.hover_tau;
    bridge::UdpSocket probe("127.0.0.1", 0);
    o.state_port = probe.port();
    return o;
  }
  std::vector<std::string> telloBridgeArgs(FakeTello& f, const FakeTello::Options& o,
                                           const std::string& domain) {
    return {"bridge",         "tello",
            "--drone",        "0",
            "--ip",           "127.0.0.1",
            "--command-port", std::to_string(f.commandPort()),
            "--state-port",   std::to_string(o.state_port),
            "--bind",         "127.0.0.1",
            "--config",       kFleet,
            "--domain",       domain};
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
  BridgedFleet& startFleet(const std::string& domain, std::vector<std::string> bridge_args,
                           int duration_s) {
    fleets_.push_back(std::make_unique<BridgedFleet>(kFleet, domain, std::move(bridge_args),
                                                     dir_.string(), duration_s));
    return *fleets_.back();
  }
  const std::string kFleet = kConfig + "/fleet_paper_square.yaml";
  /// The log of a process start() started (its stdout and stderr), for failure messages.
  std::string logOf(const std::string& name) const {
    std::ifstream in(dir_ / (name + ".log"));
    std::ostringstream text;
    text << in.rdbuf();
    return name + ":\n" + text.str();
  }
  /// kFleet with `service_keys` (indented lines) added to its service section, in the test's
  /// folder.
  std::string fleetWith(const std::string& service_keys) {
    std::ifstream in(kFleet);
    std::ostringstream text;
    text << in.rdbuf();
    std::string yaml = text.str();
    const auto at = yaml.find("\nservice:\n");
    EXPECT_NE(at, std::string::npos) << kFleet << " has no service section";
    if (at != std::string::npos) yaml.insert(at + 10, service_keys);
    const std::string path = (dir_ / "fleet.yaml").string();
    std::ofstream(path) << yaml;
    return path;
  }
  fs::path dir_;
  std::vector<std::unique_ptr<BridgedFleet>> fleets_;
  std::vector<std::unique_ptr<Process>> procs_;
};

// Reads DroneHealth samples (source bridge or mocap) and keeps their events; a thread takes
// them every 10 ms (the reader keeps 8 per drone: an event must be taken before 8 more samples).
struct HealthReader {
  explicit HealthReader(const FleetTopics& t)
      : reader(service::makeHealthEndpoint(t.participant, t.health, service::Role::kReader)) {
    thread = std::thread([this] {
      while (running) {
        {
          std::lock_guard<std::mutex> l(m);
          poll();
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
      }
    });
  }
  ~HealthReader() {
    running = false;
    thread.join();
  }
  Entity reader;
  std::mutex m;
  std::atomic<bool> running{true};
  std::thread thread;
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
      {
        std::lock_guard<std::mutex> l(m);
        if (pred(*this)) return true;
      }
      dds_sleepfor(DDS_MSECS(20));
    }
    return false;
  }
};

template <class Row>
Vec6 truthAt(const std::vector<Row>& rows, int64_t wall) {
  auto it = std::lower_bound(rows.begin(), rows.end(), wall,
                             [](const Row& r, int64_t t) { return r.wall_ns < t; });
  if (it == rows.begin()) return it->x;
  if (it == rows.end()) return rows.back().x;
  const auto& b = *it;
  const auto& a = *(it - 1);
  const double s = double(wall - a.wall_ns) / double(b.wall_ns - a.wall_ns);
  return a.x + s * (b.x - a.x);
}

// The mission's t0 lies this long before a manager update's due time: a switch falls on that
// update unless it starts more than 10 ms early (never: it starts on time or late).
constexpr int64_t kLeadNs = 10'000'000;
constexpr int64_t kPeriodNs = 100'000'000;  // the fleet's control period

// With serve, mocap and a bridge running on `domain` and drone 0 tracking: schedules the paper's
// square (config/missions/paper_square.yaml) with its t0 kLeadNs before a manager update about 2 s
// ahead, so that the target switches fall on the same updates as in `run`, and waits until it is
// flown. Returns t0 (wall ns), 0 if drone 0 never tracked.
int64_t flyPaperSquare(
    BridgeE2E* test, Peer& peer, const std::string& domain,
    const std::function<Process&(const std::string&, std::vector<std::string>)>& start) {
  if (!peer.waitForStatus(
          [&](const fleetmpc_msg_FleetStatus& st) {
            const auto* e = entryFor(st, 0);
            return e && e->mode == fleetmpc_msg_MODE_TRACKING;
          },
          20))
    return 0;
  // The updates' schedule: an update's stamp is its due time plus how late it started (>= 0), so
  // the earliest phase over ten updates is the schedule's.
  const int64_t period = 100'000'000;
  int64_t first = 0, earliest = INT64_MAX;
  for (int i = 0; i < 10; ++i) {
    peer.waitForStatus(
        [&](const fleetmpc_msg_FleetStatus& st) {
          if (first == 0) first = st.stamp_ns;
          const int64_t d =
              ((st.stamp_ns - first) % period + period + period / 2) % period - period / 2;
          earliest = std::min(earliest, d);
          return true;
        },
        1);
  }
  int64_t t0 = first + earliest - kLeadNs;
  while (t0 < service::wallNs() + 2'000'000'000LL) t0 += period;
  char t0s[32];
  std::snprintf(t0s, sizeof t0s, "%.6f", t0 * 1e-9);
  Process& mission = start("mission", {"mission", kConfig + "/missions/paper_square.yaml",
                                       "--domain", domain, "--t0", t0s, "--duration", "40"});
  const int64_t end = t0 + 35'500'000'000LL;
  while (service::wallNs() < end) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  mission.stop();
  (void)test;
  return t0;
}

// The worst distance of the true positions from `run`'s trajectory.csv at each of its updates,
// for the best of three alignments: as scheduled, or the whole flight one control period earlier
// or later. The mission's t0 is put kLeadNs before an update estimated from the status stamps;
// when the switch still falls on the neighbouring update (a late status sample, a late target),
// the whole flight is shifted by one period, 0.2 m while the drone flies at 2 m/s, which is the
// schedule's alignment and not the loop's fidelity.
template <class Row>
double worstAgainstRun(const fs::path& run_csv, const std::vector<Row>& truth, int64_t t0,
                       const char* what) {
  const auto expected = readTrajectory(run_csv);
  EXPECT_EQ(expected.size(), 350u);
  double best = std::numeric_limits<double>::infinity();
  for (const int64_t shift : {int64_t{0}, -kPeriodNs, kPeriodNs}) {
    double worst = 0.0, sum2 = 0.0;
    long worst_t = 0;
    for (const auto& [key, e] : expected) {
      const Vec6 x = truthAt(truth, t0 + kLeadNs + shift + key.first * 1'000'000LL);
      const double d = std::hypot(x[0] - e.x, x[1] - e.y, x[2] - e.z);
      sum2 += d * d;
      if (d > worst) {
        worst = d;
        worst_t = key.first;
      }
    }
    std::printf("%s closed loop vs run, shifted %+.1f s: worst %.3f m at t = %.1f s, rms %.3f m\n",
                what, shift * 1e-9, worst, worst_t * 1e-3,
                std::sqrt(sum2 / std::max<std::size_t>(1, expected.size())));
    best = std::min(best, worst);
  }
  return best;
}

// The flight against `run` once a second (t, run's position, the true one), for a failure
// message: a landing, a hover or a leg not flown shows at a glance.
template <class Row>
std::string flightTrace(const fs::path& run_csv, const std::vector<Row>& truth, int64_t t0) {
  std::string text = "t [s]   run (x, y, z)            true (x, y, z)\n";
  for (const auto& [key, e] : readTrajectory(run_csv)) {
    if (key.first % 1000 != 0) continue;
    const Vec6 x = truthAt(truth, t0 + kLeadNs + key.first * 1'000'000LL);
    char line[120];
    std::snprintf(line, sizeof line, "%5.1f  %6.3f %6.3f %6.3f   %6.3f %6.3f %6.3f\n",
                  key.first * 1e-3, e.x, e.y, e.z, x[0], x[1], x[2]);
    text += line;
  }
  return text;
}

// What may explain a closed loop's miss (known-gaps: a 0.138 m miss once, not reproduced): the
// manager's deadline misses and latest start, the fake's stalls (its 5 ms steps run late, the
// truth rows 10 ms apart), and (AR.Drone) the longest gap between PCMDs in the flight (dropped
// or late commands). Printed with every flight.
std::string loopDiagnostics(const std::string& serve_log,
                            const std::vector<FakePlant::TruthRow>& truth, int64_t t0,
                            const std::vector<FakeArdrone::PcmdRow>* pcmds) {
  int misses = 0;
  for (auto p = serve_log.find("deadline miss"); p != std::string::npos;
       p = serve_log.find("deadline miss", p + 1))
    ++misses;
  const int64_t end = t0 + 35'000'000'000LL;
  int64_t worst_truth = 0, worst_pcmd = 0, first_mono = 0;
  for (std::size_t i = 1; i < truth.size(); ++i) {
    if (truth[i].wall_ns < t0 || truth[i].wall_ns > end) continue;
    if (first_mono == 0) first_mono = truth[i].mono_ns;
    worst_truth = std::max(worst_truth, truth[i].mono_ns - truth[i - 1].mono_ns);
  }
  if (pcmds && first_mono != 0) {
    const int64_t last_mono = first_mono + (end - t0);
    for (std::size_t i = 1; i < pcmds->size(); ++i) {
      if ((*pcmds)[i].mono_ns < first_mono || (*pcmds)[i].mono_ns > last_mono) continue;
      worst_pcmd = std::max(worst_pcmd, (*pcmds)[i].mono_ns - (*pcmds)[i - 1].mono_ns);
    }
  }
  char text[200];
  std::snprintf(text, sizeof text,
                "loop: %d manager deadline misses, fake's longest truth gap %.1f ms (10 expected), "
                "longest PCMD gap %.1f ms (30 expected; 0: not an AR.Drone)",
                misses, worst_truth * 1e-6, worst_pcmd * 1e-6);
  std::printf("%s\n", text);
  return text;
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
  BridgedFleet& fleet = startFleet(domain, bridgeArgs(fake, domain), 60);
  Process& serve = fleet.serve;
  Process& bridge = fleet.bridge;
  auto starter = [this](const std::string& n, std::vector<std::string> a) -> Process& {
    return start(n, std::move(a));
  };
  const int64_t t0 = flyPaperSquare(this, peer, domain, starter);
  ASSERT_NE(t0, 0) << serve.log() << bridge.log();
  fake.stop();
  const auto pcmds = fake.pcmds();
  const std::string why = loopDiagnostics(serve.log(), fake.truth(), t0, &pcmds);
  EXPECT_LT(worstAgainstRun(dir_ / "run" / "trajectory.csv", fake.truth(), t0, "AR.Drone"), 0.10)
      << why << "\n"
      << flightTrace(dir_ / "run" / "trajectory.csv", fake.truth(), t0) << bridge.log()
      << serve.log() << logOf("mission");
  EXPECT_EQ(fake.ignored_seq, 0) << "every AT command had a new sequence number";
}

// The same with a fake Tello: rc integers (1 % steps) instead of PCMD floats, the state string
// instead of navdata. Then SIGINT: the bridge sends land and the Tello lands.
TEST_F(BridgeE2E, TelloPaperSquareMatchesRun) {
  const std::string domain = "187";
  Process& run = start("run", {"run", kConfig + "/paper_square.yaml", "--out",
                               (dir_ / "run").string(), "--no-plots", "--quiet"});
  ASSERT_EQ(run.wait(60), 0) << run.log();
  FakeTello::Options o = telloOptions(187);
  FakeTello fake(o);
  fake.start();
  Peer peer(187);
  BridgedFleet& fleet = startFleet(domain, telloBridgeArgs(fake, o, domain), 60);
  Process& serve = fleet.serve;
  Process& bridge = fleet.bridge;
  auto starter = [this](const std::string& n, std::vector<std::string> a) -> Process& {
    return start(n, std::move(a));
  };
  const int64_t t0 = flyPaperSquare(this, peer, domain, starter);
  ASSERT_NE(t0, 0) << serve.log() << bridge.log();
  const std::string why = loopDiagnostics(serve.log(), fake.truth(), t0, nullptr);
  EXPECT_LT(worstAgainstRun(dir_ / "run" / "trajectory.csv", fake.truth(), t0, "Tello"), 0.10)
      << why << "\nfake Tello: " << fake.rc_count << " rc (" << fake.zero_rc << " zero), "
      << fake.lands << " land commands, " << fake.self_landings << " landings by itself, "
      << (fake.airborne ? "airborne" : "on the floor") << "\n"
      << flightTrace(dir_ / "run" / "trajectory.csv", fake.truth(), t0) << bridge.log()
      << serve.log() << logOf("mission");
  EXPECT_TRUE(fake.sdk) << "the bridge entered SDK mode (command)";
  EXPECT_EQ(fake.bad_rc, 0) << "every rc datagram parsed";
  bridge.signal(SIGINT);
  EXPECT_EQ(bridge.wait(8), 0) << bridge.log();
  EXPECT_GT(fake.lands, 0);
  EXPECT_FALSE(fake.airborne);
}

// Tracking commands for drone 0 at 10 Hz from this process (a stand-in manager), pausable.
class CommandSource {
 public:
  explicit CommandSource(const FleetTopics& t)
      : writer_(service::makeCommandEndpoint(t.participant, t.command, service::Role::kWriter)) {
    thread_ = std::thread([this] {
      uint64_t seq = 0;
      while (running_) {
        if (!paused_) {
          fleetmpc_msg_VelocityCommand c{};
          c.drone_id = 0;
          c.seq = ++seq;
          c.stamp_ns = service::wallNs();
          c.u_f = 0.05;
          c.mode = mode_;
          dds_write(writer_, &c);
          last_ns_ = monotonicNs();
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
      }
    });
  }
  ~CommandSource() {
    running_ = false;
    thread_.join();
  }
  void pause(bool p) { paused_ = p; }
  int64_t lastNs() const { return last_ns_; }

 private:
  Entity writer_;
  std::atomic<bool> running_{true}, paused_{false};
  std::atomic<uint8_t> mode_{fleetmpc_msg_MODE_TRACKING};
  std::atomic<int64_t> last_ns_{0};
  std::thread thread_;
};

// The first PCMD of the given kind received at or after t (CLOCK_MONOTONIC); -1: none.
int64_t firstPcmdAfter(FakeArdrone& f, int64_t t, bool progressive) {
  for (const auto& p : f.pcmds())
    if (p.mono_ns >= t && p.progressive == progressive) return p.mono_ns;
  return -1;
}

// The first PCMD flag 0 after t that follows a progressive one: the end of tracking (a hover
// before the last command was taken, e.g. the bridge's start before navdata, is not it).
int64_t firstHoverAfterTracking(FakeArdrone& f, int64_t t) {
  const auto p = f.pcmds();
  for (std::size_t i = 1; i < p.size(); ++i)
    if (p[i].mono_ns > t && !p[i].progressive && p[i - 1].progressive) return p[i].mono_ns;
  return -1;
}

bool waitUntil(const std::function<bool()>& pred, double timeout_s) {
  const int64_t end = monotonicNs() + static_cast<int64_t>(timeout_s * 1e9);
  while (monotonicNs() < end) {
    if (pred()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return false;
}

// Drone 0's statuses over the next `seconds` (those stamped from `from_stamp_ns` on: earlier ones
// may still wait in the reader): how many name it, and how many of those say tracking. `seen`
// is called with every status, for a test's own checks (an event).
struct ModeCount {
  int entries = 0, tracking = 0;
};
ModeCount countModes(Peer& peer, double seconds, int64_t from_stamp_ns = 0,
                     const std::function<void(const fleetmpc_msg_FleetStatus&)>& seen = {}) {
  ModeCount c;
  const int64_t end = monotonicNs() + static_cast<int64_t>(seconds * 1e9);
  peer.waitForStatus(
      [&](const fleetmpc_msg_FleetStatus& st) {
        if (st.stamp_ns < from_stamp_ns) return false;
        if (seen) seen(st);
        if (const auto* e = entryFor(st, 0)) {
          ++c.entries;
          c.tracking += e->mode == fleetmpc_msg_MODE_TRACKING;
        }
        return c.entries > 0 && monotonicNs() > end;
      },
      seconds + 10);
  return c;
}

int trials(int ci) {
  const char* t = std::getenv("FLEETMPC_BRIDGE_TRIALS");
  return t ? std::max(1, std::atoi(t)) : ci;
}

struct Figures {
  std::vector<double> v;
  void print(const char* what) {
    std::sort(v.begin(), v.end());
    std::printf("%s: %zu trials, min %.3f s, median %.3f s, max %.3f s\n", what, v.size(),
                v.front(), v[v.size() / 2], v.back());
  }
};

// Given a flying drone tracking commands, when the commands stop (the manager hangs), then the
// bridge hovers (PCMD flag 0) within the watchdog (0.25 s) of the last command (it ticks at the
// watchdog's expiry), says so (health event watchdog), and tracks again when commands return.
// FLEETMPC_BRIDGE_TRIALS repeats it (tools/bridge_faults.sh: the README's figures).
TEST_F(BridgeE2E, CommandSilenceHovers) {
  FakeArdrone fake(fakeOptions(181));
  fake.start();
  Peer peer(181);
  HealthReader health(peer.topics);
  CommandSource cmds(peer.topics);
  Process& bridge = start("bridge", bridgeArgs(fake, "181"));
  Figures hover;
  const int n = trials(3);
  int64_t resumed = 0;
  for (int k = 0; k < n; ++k) {
    // Tracking again: a command sent after the resume, flown, and the newest PCMDs progressive
    // (2 of 100 trials once passed the weaker check of one progressive PCMD after the command
    // while the bridge still hovered, and measured 0 s).
    ASSERT_TRUE(waitUntil(
        [&] {
          const auto p = fake.pcmds();
          return cmds.lastNs() > resumed && p.size() >= 2 && p.back().progressive &&
                 p[p.size() - 2].progressive && p[p.size() - 2].mono_ns > cmds.lastNs();
        },
        10))
        << bridge.log();
    cmds.pause(true);
    std::this_thread::sleep_for(std::chrono::milliseconds(150));
    const int64_t last = cmds.lastNs();
    ASSERT_TRUE(waitUntil([&] { return firstHoverAfterTracking(fake, last) > 0; }, 2));
    const double d = (firstHoverAfterTracking(fake, last) - last) * 1e-9;
    hover.v.push_back(d);
    EXPECT_GT(d, 0.25 - 0.005) << "hovered before the watchdog";
    EXPECT_LT(d, 0.25 + 0.03 + 0.05) << "watchdog + one tick + scheduling";
    resumed = monotonicNs();
    cmds.pause(false);
  }
  hover.print("command silence -> hover");
  EXPECT_TRUE(health.waitFor(
      [](const HealthReader& h) {
        return h.has(fleetmpc_msg_HEALTH_SOURCE_BRIDGE, "watchdog") &&
               h.has(fleetmpc_msg_HEALTH_SOURCE_BRIDGE, "tracking");
      },
      5));
}

// Given a flying drone tracking commands, when the commands stop for --land-after (1 s here;
// default 5 s: the manager is gone), then the bridge sends AT*REF land, the drone lands and the
// health says landed. FLEETMPC_BRIDGE_TRIALS repeats it, each trial a new drone and bridge.
TEST_F(BridgeE2E, CommandSilenceLands) {
  Figures land;
  const int n = trials(1);
  for (int k = 0; k < n; ++k) {
    FakeArdrone fake(fakeOptions(182));
    fake.start();
    Peer peer(182);
    HealthReader health(peer.topics);
    CommandSource cmds(peer.topics);
    std::vector<std::string> args = bridgeArgs(fake, "182");
    args.insert(args.end(), {"--land-after", "1"});
    Process bridge(
        [&] {
          args.insert(args.begin(), kCli);
          return args;
        }(),
        (dir_ / "bridge_land.log").string());
    ASSERT_TRUE(waitUntil(
        [&] { return cmds.lastNs() > 0 && firstPcmdAfter(fake, cmds.lastNs(), true) > 0; }, 10))
        << bridge.log();
    cmds.pause(true);
    std::this_thread::sleep_for(std::chrono::milliseconds(150));
    const int64_t last = cmds.lastNs();
    ASSERT_TRUE(waitUntil([&] { return fake.refs_land > 0; }, 3)) << bridge.log();
    land.v.push_back((monotonicNs() - last) * 1e-9);
    EXPECT_GT(land.v.back(), 1.0 - 0.005);
    EXPECT_LT(land.v.back(), 1.0 + 0.03 + 0.05);
    EXPECT_TRUE(waitUntil([&] { return fake.landed(); }, 5));
    EXPECT_TRUE(health.waitFor(
        [](const HealthReader& h) {
          return h.has(fleetmpc_msg_HEALTH_SOURCE_BRIDGE, "landing") &&
                 h.last.flying == fleetmpc_msg_FLYING_LANDED;
        },
        5));
    EXPECT_EQ(bridge.stop(), 0) << bridge.log();
  }
  land.print("command silence -> land (land_after 1 s)");
}

// Given a flying drone, when the bridge gets SIGINT, then it sends AT*REF land until the drone
// reports landed, and exits 0.
TEST_F(BridgeE2E, SigintLands) {
  FakeArdrone fake(fakeOptions(186));
  fake.start();
  Process& bridge = start("bridge", bridgeArgs(fake, "186"));
  ASSERT_TRUE(waitUntil([&] { return !fake.pcmds().empty(); }, 10)) << bridge.log();
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // navdata heard: flying
  bridge.signal(SIGINT);
  EXPECT_EQ(bridge.wait(8), 0) << bridge.log();
  EXPECT_GT(fake.refs_land, 0);
  EXPECT_TRUE(fake.landed());
  EXPECT_NE(bridge.log().find("drone landed"), std::string::npos) << bridge.log();
}

// Given serve + mocap + bridge + fake tracking, when the battery falls to 15 % (threshold 20),
// then the bridge lands the drone, and the manager takes it out of the plan (event grounded,
// mode grounded) instead of holding it as a lost obstacle.
TEST_F(BridgeE2E, LowBatteryLandsAndTheManagerGroundsTheDrone) {
  const std::string domain = "183";
  FakeArdrone fake(fakeOptions(183));
  fake.start();
  Peer peer(183);
  BridgedFleet& fleet = startFleet(domain, bridgeArgs(fake, domain), 30);
  Process& serve = fleet.serve;
  Process& bridge = fleet.bridge;
  ASSERT_TRUE(peer.waitForStatus(
      [](const fleetmpc_msg_FleetStatus& st) {
        const auto* e = entryFor(st, 0);
        return e && e->mode == fleetmpc_msg_MODE_TRACKING;
      },
      20))
      << serve.log();
  fake.battery = 15.0;
  bool grounded_event = false;
  EXPECT_TRUE(peer.waitForStatus(
      [&](const fleetmpc_msg_FleetStatus& st) {
        grounded_event = grounded_event || hasEvent(st, "grounded", 0);
        const auto* e = entryFor(st, 0);
        return grounded_event && e && e->mode == fleetmpc_msg_MODE_GROUNDED;
      },
      10))
      << serve.log() << bridge.log();
  EXPECT_TRUE(fake.landed());
  EXPECT_NE(bridge.log().find("landing: battery 15% at or below 20%"), std::string::npos)
      << bridge.log();
}

// Protocol faults, each giving hover and a health event: no navdata from the start
// (no_telemetry), garbage datagrams instead of navdata
// (bad_telemetry, then link_lost: hover), navdata that stops (the drone stops answering:
// link_lost, hover), and a reboot mid-flight (drone_rebooted: AT sequence numbers from 1 again,
// navdata asked for again; the fake lands on reboot: the bridge reports landed).
TEST_F(BridgeE2E, ProtocolFaultsHoverAndReport) {
  FakeArdrone fake(fakeOptions(184));
  fake.start();
  Peer peer(184);
  HealthReader health(peer.topics);
  CommandSource cmds(peer.topics);
  // No navdata from the start: tracking commands arrive, but nothing is known of the drone:
  // hover only, and no_telemetry.
  fake.navdata = FakeArdrone::Navdata::kMute;
  Process& bridge = start("bridge", bridgeArgs(fake, "184"));
  EXPECT_TRUE(health.waitFor(
      [](const HealthReader& h) {
        return h.has(fleetmpc_msg_HEALTH_SOURCE_BRIDGE, "no_telemetry");
      },
      10))
      << bridge.log();
  EXPECT_FALSE(fake.pcmds().empty());
  EXPECT_EQ(firstPcmdAfter(fake, 0, true), -1) << "flew a command without telemetry";
  fake.navdata = FakeArdrone::Navdata::kNormal;
  auto tracking = [&] { return firstPcmdAfter(fake, monotonicNs() - 50'000'000, true) > 0; };
  ASSERT_TRUE(waitUntil(tracking, 10)) << bridge.log();
  const auto hovering = [&](int64_t since) {
    return waitUntil([&] { return firstPcmdAfter(fake, since, false) > 0; }, 2);
  };
  // Garbage.
  int64_t t = monotonicNs();
  fake.navdata = FakeArdrone::Navdata::kGarbage;
  EXPECT_TRUE(hovering(t)) << "garbage navdata: hover (link lost)";
  EXPECT_LT((firstPcmdAfter(fake, t, false) - t) * 1e-9, 0.5 + 0.066 + 0.1);
  fake.navdata = FakeArdrone::Navdata::kNormal;
  EXPECT_TRUE(waitUntil(tracking, 3)) << "tracking again with valid navdata";
  // Silence.
  t = monotonicNs();
  fake.navdata = FakeArdrone::Navdata::kMute;
  EXPECT_TRUE(hovering(t)) << "no navdata: hover";
  fake.navdata = FakeArdrone::Navdata::kNormal;
  EXPECT_TRUE(waitUntil(tracking, 3));
  // Reboot.
  fake.reboot();
  EXPECT_TRUE(health.waitFor(
      [](const HealthReader& h) {
        return h.has(fleetmpc_msg_HEALTH_SOURCE_BRIDGE, "drone_rebooted") &&
               h.last.flying == fleetmpc_msg_FLYING_LANDED;
      },
      5))
      << bridge.log();
  EXPECT_TRUE(health.waitFor(
      [](const HealthReader& h) {
        return h.has(fleetmpc_msg_HEALTH_SOURCE_BRIDGE, "bad_telemetry") &&
               h.has(fleetmpc_msg_HEALTH_SOURCE_BRIDGE, "link_lost");
      },
      2));
  EXPECT_LE(fake.ignored_seq, 2) << "after the reboot the bridge restarted at sequence 1";
}

// Given serve + mocap + bridge + fake tracking, when the markers are lost (no poses), then the
// mocap reports pose_lost, publishes nothing, the manager finds the state stale and commands
// hover: the drone hovers within stale_after (0.3 s) + one control period (two if an update runs
// late);
// when the poses return it tracks again; `fleetmpc status` shows the mocap's pose_lost.
// FLEETMPC_BRIDGE_TRIALS repeats it.
TEST_F(BridgeE2E, MocapLossHovers) {
  const std::string domain = "185";
  FakeArdrone fake(fakeOptions(185));
  fake.start();
  Peer peer(185);
  HealthReader health(peer.topics);
  BridgedFleet& fleet = startFleet(domain, bridgeArgs(fake, domain), 600);
  Process& serve = fleet.serve;
  Process& bridge = fleet.bridge;
  Process& status = start("status", {"status", "--domain", domain, "--refresh", "0.2"});
  auto tracking = [&] { return firstPcmdAfter(fake, monotonicNs() - 50'000'000, true) > 0; };
  Figures loss;
  const int n = trials(2);
  int64_t resumed = 0;
  for (int k = 0; k < n; ++k) {
    // Tracking again since the poses came back (the manager found the state fresh).
    ASSERT_TRUE(
        waitUntil([&] { return firstPcmdAfter(fake, resumed + 100'000'000, true) > 0; }, 20))
        << serve.log() << bridge.log();
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    ASSERT_TRUE(tracking());
    const int64_t t = monotonicNs();
    fake.poses_muted = true;
    ASSERT_TRUE(waitUntil([&] { return firstPcmdAfter(fake, t, false) > 0; }, 2));
    const double d = (firstPcmdAfter(fake, t, false) - t) * 1e-9;
    loss.v.push_back(d);
    // stale_after, up to one control period to the next update, and one more when that update
    // is late on a loaded machine (seen: 0.517 s once in 100 trials on 2 shared cores).
    EXPECT_LT(d, 0.3 + 2 * 0.1 + 0.03 + 0.03);
    resumed = monotonicNs();
    fake.poses_muted = false;
  }
  loss.print("mocap loss -> hover");
  EXPECT_TRUE(waitUntil(tracking, 5)) << "tracking again once the poses are back";
  EXPECT_TRUE(health.waitFor(
      [](const HealthReader& h) { return h.has(fleetmpc_msg_HEALTH_SOURCE_MOCAP, "pose_lost"); },
      3));
  EXPECT_TRUE(waitUntil(
      [&] { return status.log().find("event mocap/pose_lost (drone 0)") != std::string::npos; }, 3))
      << status.log();
}

// Given serve + mocap + bridge + fake AR.Drone tracking, when a second node publishes poses for
// the same body (10 cm from the true one, inside the filter's jump gate, at 100 Hz for 2 s),
// then the mocap publishes no state from either (pose_duplicate): the drone is stale for the
// manager and hovers within stale_after + two periods, and tracks again once the second writer
// has been silent for state_timeout (pose_unique).
TEST_F(BridgeE2E, SecondPoseWriterForOneBodyHovers) {
  const std::string domain = "202";
  FakeArdrone fake(fakeOptions(202));
  fake.start();
  Peer peer(202);
  HealthReader health(peer.topics);
  BridgedFleet& fleet = startFleet(domain, bridgeArgs(fake, domain), 60);
  auto tracking = [&] { return firstPcmdAfter(fake, monotonicNs() - 50'000'000, true) > 0; };
  ASSERT_TRUE(waitUntil(tracking, 20)) << fleet.serve.log() << fleet.bridge.log();
  const service::FleetConfig c = service::loadFleetConfig(kFleet);
  const std::string name = service::ros2PoseTopic(c.service.ros2.prefix, 0);
  Entity topic(dds_create_topic(peer.topics.participant, &geometry_msgs_msg_dds__PoseStamped__desc,
                                name.c_str(), nullptr, nullptr));
  Entity second =
      service::makeRosPoseEndpoint(peer.topics.participant, topic, service::Role::kWriter);
  ASSERT_TRUE(waitForMatch(second, 1, 10));
  const int64_t t = monotonicNs();
  std::thread intruder([&] {
    char frame[] = "world";
    const Vec6 x0 = c.scenario.drones.front().initial_state;
    while (monotonicNs() < t + 2'000'000'000LL) {
      geometry_msgs_msg_dds__PoseStamped_ ps{};
      const int64_t now = service::wallNs();
      ps.header.stamp.sec = static_cast<int32_t>(now / 1000000000);
      ps.header.stamp.nanosec = static_cast<uint32_t>(now % 1000000000);
      ps.header.frame_id = frame;
      ps.pose.position.x = x0[0] + 0.1;
      ps.pose.position.y = x0[1];
      ps.pose.position.z = x0[2];
      ps.pose.orientation.w = 1.0;
      dds_write(second, &ps);
      dds_sleepfor(DDS_MSECS(10));
    }
  });
  const bool hovered = waitUntil([&] { return firstPcmdAfter(fake, t, false) > 0; }, 2);
  intruder.join();
  ASSERT_TRUE(hovered) << fleet.mocap.log() << fleet.serve.log();
  const double d = (firstPcmdAfter(fake, t, false) - t) * 1e-9;
  std::printf("second pose writer -> hover: %.3f s\n", d);
  EXPECT_LT(d, 0.3 + 2 * 0.1 + 0.03 + 0.03) << fleet.serve.log();
  EXPECT_TRUE(health.waitFor(
      [](const HealthReader& h) {
        return h.has(fleetmpc_msg_HEALTH_SOURCE_MOCAP, "pose_duplicate");
      },
      3))
      << fleet.mocap.log();
  const int64_t quiet = monotonicNs();
  EXPECT_TRUE(waitUntil([&] { return firstPcmdAfter(fake, quiet + 1'000'000'000LL, true) > 0; }, 6))
      << "tracking again once the second writer is silent\n"
      << fleet.mocap.log() << fleet.serve.log();
  EXPECT_TRUE(health.waitFor(
      [](const HealthReader& h) { return h.has(fleetmpc_msg_HEALTH_SOURCE_MOCAP, "pose_unique"); },
      3))
      << fleet.mocap.log();
}

// Given serve + mocap + bridge + fake tracking, when the bridge dies (SIGKILL) while the mocap
// still publishes the drone's state, then the manager stops flying it: within state_timeout
// (1 s) of the last health sample it is silent (event bridge_silent, hover commands, an
// obstacle), since nobody flies its commands. The operator's remove is refused while the mocap
// still sees it; once the mocap lost it too, remove is taken, and when the mocap sees it again it
// rejoins silent (bridge_silent said again: its bridge is still dead), never tracking.
TEST_F(BridgeE2E, DeadBridgeMakesTheDroneSilent) {
  const std::string domain = "188";
  FakeArdrone fake(fakeOptions(188));
  fake.start();
  Peer peer(188);
  BridgedFleet& fleet = startFleet(domain, bridgeArgs(fake, domain), 30);
  Process& serve = fleet.serve;
  Process& bridge = fleet.bridge;
  // The manager plans a drone from its mocap states alone until its bridge's first health sample
  // arrives (it cannot know that the drone has a bridge): killed before that, the bridge was
  // never heard and no bridge_silent can follow (seen 1 of 8 runs on a loaded machine, the fake
  // on the floor: the bridge started more than 2 s after it). Killed once its health, link ok,
  // has reached this peer and the manager tracks the drone after that.
  HealthReader health(peer.topics);
  ASSERT_TRUE(health.waitFor(
      [](const HealthReader& h) { return h.any && h.last.link == fleetmpc_msg_LINK_OK; }, 20))
      << bridge.log();
  const int64_t heard = service::wallNs();
  ASSERT_TRUE(peer.waitForStatus(
      [&](const fleetmpc_msg_FleetStatus& st) {
        const auto* e = entryFor(st, 0);
        return st.stamp_ns > heard + 200'000'000 && e && e->mode == fleetmpc_msg_MODE_TRACKING;
      },
      20))
      << serve.log();
  bridge.signal(SIGKILL);
  const int64_t killed = monotonicNs();
  bool event = false;
  EXPECT_TRUE(peer.waitForStatus(
      [&](const fleetmpc_msg_FleetStatus& st) {
        // The event is in one status sample, which the peer may miss: the log has it too.
        event = event || hasEvent(st, "bridge_silent", 0) ||
                serve.log().find("drone 0: bridge_silent:") != std::string::npos;
        const auto* e = entryFor(st, 0);
        return event && e && e->mode != fleetmpc_msg_MODE_TRACKING;
      },
      5))
      << serve.log();
  EXPECT_LT((monotonicNs() - killed) * 1e-9, 1.0 + 0.1 + 0.3) << serve.log();
  // The operator's remove is refused while the mocap still sees it (it is there: removed, it
  // would leave the plan until its next state), and it stays silent, never tracking.
  Process& rm = start("remove", {"remove", "--drone", "0", "--domain", domain});
  rm.wait(10);
  EXPECT_TRUE(waitUntil(
      [&] {
        return serve.log().find("drone 0: remove_refused: its states arrive") != std::string::npos;
      },
      5))
      << serve.log();
  EXPECT_EQ(serve.log().find("drone 0: removed:"), std::string::npos) << serve.log();
  const ModeCount after = countModes(peer, 2.0);
  EXPECT_GT(after.entries, 5) << serve.log();
  EXPECT_EQ(after.tracking, 0) << "a drone with a dead bridge was planned as tracking\n"
                               << serve.log();
  // Nobody hears it (the mocap stopped): lost, and then the remove is taken.
  fleet.mocap.signal(SIGSTOP);
  EXPECT_TRUE(waitUntil([&] { return serve.log().find("drone 0: lost:") != std::string::npos; }, 5))
      << serve.log();
  Process& rm2 = start("remove2", {"remove", "--drone", "0", "--domain", domain});
  EXPECT_EQ(rm2.wait(10), 0) << rm2.log();
  EXPECT_TRUE(
      waitUntil([&] { return serve.log().find("drone 0: removed:") != std::string::npos; }, 5))
      << serve.log();
  fleet.mocap.signal(SIGCONT);
  const auto count = [&](const char* line) {
    const std::string log = serve.log();
    int n = 0;
    for (auto p = log.find(line); p != std::string::npos; p = log.find(line, p + 1)) ++n;
    return n;
  };
  EXPECT_TRUE(waitUntil([&] { return count("drone 0: bridge_silent:") >= 2; }, 5)) << serve.log();
  const ModeCount rejoined = countModes(peer, 2.0);
  EXPECT_GT(rejoined.entries, 5) << serve.log();
  EXPECT_EQ(rejoined.tracking, 0) << "a rejoined drone with a dead bridge was planned as tracking\n"
                                  << serve.log();
}

// Given a FLEET.yaml listing the drone in service.bridged_drones, serve + mocap + a fake AR.Drone
// on the floor whose poses the mocap publishes, when no bridge runs yet, then the manager never
// plans the drone as tracking (nobody would fly its commands): it is silent from its first state
// (event bridge_waiting, hover commands, an obstacle); once the bridge reports and has taken it
// off (--takeoff), it is in the plan (bridge_heard, then tracking). Without the key the same states
// are planned as tracking (DeadBridgeMakesTheDroneSilent's start).
TEST_F(BridgeE2E, ListedDroneWaitsForItsBridge) {
  const std::string domain = "198";
  // On the floor, as a real drone before its bridge starts (airborne, the fake would land after
  // 2 s without a PCMD, as an AR.Drone does).
  FakeArdrone::Options o = fakeOptions(198);
  o.flying = false;
  o.initial[2] = 0.0;
  FakeArdrone fake(o);
  fake.start();
  Peer peer(198);
  HealthReader health(peer.topics);
  const std::string fleet = fleetWith("  bridged_drones: all\n");
  Process& serve = start("serve", {"serve", "--config", fleet, "--domain", domain, "--duration",
                                   "40", "--no-journal"});
  start("mocap", {"mocap", "--config", fleet, "--domain", domain, "--duration", "40"});
  const auto logged = [&](const char* code) {
    return serve.log().find(std::string("drone 0: ") + code + ":") != std::string::npos;
  };
  // Joined (the mocap's states arrive) and silent, for 3 s of statuses: never tracking.
  bool waiting_event = false;
  const ModeCount before = countModes(peer, 3.0, 0, [&](const fleetmpc_msg_FleetStatus& st) {
    waiting_event = waiting_event || hasEvent(st, "bridge_waiting", 0);
  });
  ASSERT_GT(before.entries, 10) << "the drone joined from the mocap's states\n" << serve.log();
  EXPECT_EQ(before.tracking, 0) << "planned as tracking before its bridge was heard\n"
                                << serve.log();
  EXPECT_TRUE(waiting_event || logged("bridge_waiting")) << serve.log();
  EXPECT_NE(serve.log().find("no health from its bridge yet (service.bridged_drones)"),
            std::string::npos)
      << serve.log();
  std::vector<std::string> args = bridgeArgs(fake, domain);
  args.push_back("--takeoff");
  Process& bridge = start("bridge", args);
  ASSERT_TRUE(health.waitFor(
      [](const HealthReader& h) { return h.any && h.last.link == fleetmpc_msg_LINK_OK; }, 20))
      << bridge.log();
  EXPECT_TRUE(peer.waitForStatus(
      [&](const fleetmpc_msg_FleetStatus& st) {
        const auto* e = entryFor(st, 0);
        return e && e->mode == fleetmpc_msg_MODE_TRACKING;
      },
      15))
      << serve.log() << bridge.log();
  EXPECT_TRUE(logged("bridge_heard")) << serve.log();
}

// Given a secured fleet (tools/make-certs.sh --drones 0,1: the manager, mocap, drone-0 and
// client identities) and a fake AR.Drone whose poses come from the pose-source identity, when
// serve, mocap and the bridge run with their default identities, then the bridge's health
// reaches the manager in drone 0's partition (its take-off: transit, transit_done), the drone is
// tracked and flies a target sent by `fleetmpc target` (client-operator) to within 10 cm. A
// bridge for drone 0 started with drone-1's identity cannot publish drone 0's health: it exits 1
// naming the refusal.
TEST_F(BridgeE2E, SecuredBridgeAndMocapFly) {
  const std::string domain = "199";
  const fs::path certs = dir_ / "certs";
  const std::string make = kConfig + "/../tools/make-certs.sh " + certs.string() +
                           " --drones 0,1 --clients operator > " + (dir_ / "certs.log").string() +
                           " 2>&1";
  ASSERT_EQ(std::system(make.c_str()), 0);
  const std::string fleet =
      fleetWith("  bridged_drones: all\n  security: {folder: " + certs.string() + "}\n");
  service::ServiceSettings s;
  s.security.folder = certs.string();
  s.identity = "pose-source";
  FakeArdrone::Options o = fakeOptions(199);
  o.security = service::resolveSecurity(s, "");
  o.flying = false;  // on the floor until the bridge takes it off (--takeoff)
  o.initial[2] = 0.0;
  FakeArdrone fake(o);
  fake.start();
  Process& serve = start("serve", {"serve", "--config", fleet, "--domain", domain, "--duration",
                                   "60", "--no-journal"});
  Process& mocap =
      start("mocap", {"mocap", "--config", fleet, "--domain", domain, "--duration", "60"});
  Process& status =
      start("status", {"status", "--config", fleet, "--domain", domain, "--refresh", "0.2"});
  std::vector<std::string> args = bridgeArgs(fake, domain);
  args[args.size() - 3] = fleet;  // --config: the secured file
  std::vector<std::string> takeoff = args;
  takeoff.push_back("--takeoff");
  Process& bridge = start("bridge", takeoff);
  const auto logged = [&](const std::string& line) {
    return serve.log().find(line) != std::string::npos;
  };
  // Heard: its take-off reported (transit, then transit_done), whether before its first state
  // (no bridge_waiting then) or after it (bridge_waiting, bridge_heard).
  EXPECT_TRUE(waitUntil([&] { return logged("drone 0: transit_done:"); }, 30))
      << serve.log() << mocap.log() << bridge.log();
  EXPECT_TRUE(logged("drone 0: join:")) << serve.log();
  // `fleetmpc status` (client-operator) reads the bridge's own events in drone 0's partition.
  EXPECT_TRUE(waitUntil(
      [&] { return status.log().find("event bridge/flying_state (drone 0)") != std::string::npos; },
      10))
      << status.log();
  const int64_t heard = monotonicNs();
  EXPECT_TRUE(waitUntil([&] { return firstPcmdAfter(fake, heard, true) > 0; }, 10))
      << "the bridge never flew a tracking command\n"
      << serve.log() << bridge.log();
  Process& target = start("target", {"target", "--config", fleet, "--domain", domain, "--drone",
                                     "0", "--pos", "0.5,1.0,1.2"});
  EXPECT_EQ(target.wait(20), 0) << target.log() << serve.log();
  const auto near = [&] {
    const auto t = fake.truth();
    if (t.empty()) return false;
    const Vec6& x = t.back().x;
    return std::hypot(x[0] - 0.5, x[1] - 1.0, x[2] - 1.2) < 0.10;
  };
  EXPECT_TRUE(waitUntil(near, 20)) << serve.log() << bridge.log();
  std::vector<std::string> rogue = args;
  rogue.push_back("--identity");
  rogue.push_back("drone-1");
  rogue.push_back("--duration");
  rogue.push_back("5");
  Process& wrong = start("rogue_bridge", rogue);
  EXPECT_EQ(wrong.wait(20), 1) << wrong.log();
  EXPECT_NE(wrong.log().find("Not Allowed By Security"), std::string::npos) << wrong.log();
}

// Given serve + mocap + bridge A + fake tracking, when a second bridge B for the same drone
// starts (an operator's slip: two bridges fly one drone), then the manager plans the drone
// silent (event bridge_duplicate, never tracking while both report) instead of following either
// bridge's health; when A dies, B speaks for the drone after state_timeout (bridge_unique) and
// the drone is tracked again.
TEST_F(BridgeE2E, SecondBridgeForOneDroneHoldsIt) {
  const std::string domain = "201";
  FakeArdrone fake(fakeOptions(201));
  fake.start();
  Peer peer(201);
  HealthReader health(peer.topics);
  BridgedFleet& fleet = startFleet(domain, bridgeArgs(fake, domain), 40);
  Process& serve = fleet.serve;
  ASSERT_TRUE(health.waitFor(
      [](const HealthReader& h) { return h.any && h.last.link == fleetmpc_msg_LINK_OK; }, 20))
      << fleet.bridge.log();
  const auto tracking = [](const fleetmpc_msg_FleetStatus& st) {
    const auto* e = entryFor(st, 0);
    return e && e->mode == fleetmpc_msg_MODE_TRACKING;
  };
  ASSERT_TRUE(peer.waitForStatus(tracking, 20)) << serve.log();
  const auto logged = [&](const std::string& line) {
    return serve.log().find(line) != std::string::npos;
  };
  Process& second = start("bridge_b", bridgeArgs(fake, domain));
  ASSERT_TRUE(waitUntil([&] { return logged("drone 0: bridge_duplicate:"); }, 10))
      << serve.log() << second.log();
  // The statuses of the updates after the event (those before it may still wait in the reader).
  const ModeCount both = countModes(peer, 2.0, service::wallNs());
  EXPECT_GT(both.entries, 5) << serve.log();
  EXPECT_EQ(both.tracking, 0) << "tracked while two bridges reported\n" << serve.log();
  fleet.bridge.signal(SIGKILL);
  const int64_t killed = monotonicNs();
  EXPECT_TRUE(waitUntil([&] { return logged("drone 0: bridge_unique:"); }, 5)) << serve.log();
  EXPECT_TRUE(peer.waitForStatus(tracking, 5)) << serve.log() << second.log();
  std::printf("first bridge killed -> tracked on the second: %.3f s\n",
              (monotonicNs() - killed) * 1e-9);
}

// Given serve + mocap + bridge + fake tracking, when the navdata stops (the drone's Wi-Fi link
// is lost while the mocap still sees it), then the bridge hovers its drone (link lost after the
// telemetry timeout, 0.5 s) and the manager plans it as silent: event bridge_link_down, hover
// commands (MODE_HOVER_STALE: an obstacle for the others) within the telemetry timeout + one
// health period + two control periods; when the navdata returns it is back in the plan
// (bridge_link_ok, tracking). While the link was down the bridge's event is link_lost, not
// watchdog: commands kept coming.
TEST_F(BridgeE2E, LinkLossMakesTheDroneSilentAndReadmitsIt) {
  const std::string domain = "189";
  FakeArdrone fake(fakeOptions(189));
  fake.start();
  Peer peer(189);
  HealthReader health(peer.topics);
  BridgedFleet& fleet = startFleet(domain, bridgeArgs(fake, domain), 60);
  Process& serve = fleet.serve;
  Process& bridge = fleet.bridge;
  Process& status = start("status", {"status", "--domain", domain, "--refresh", "0.2"});
  // The event is in one status sample, which the peer may miss: serve's log has it too (a new
  // line since `before`; the bridge's start, link waiting, gave one already).
  const auto count = [&](const std::string& code) {
    const std::string log = serve.log(), line = "drone 0: " + code + ":";
    int n = 0;
    for (auto p = log.find(line); p != std::string::npos; p = log.find(line, p + 1)) ++n;
    return n;
  };
  const auto mode = [&](uint8_t want, bool* event, const char* code) {
    const int before = count(code);
    return [&, want, event, code, before](const fleetmpc_msg_FleetStatus& st) {
      *event = *event || hasEvent(st, code, 0) || count(code) > before;
      const auto* e = entryFor(st, 0);
      return *event && e && e->mode == want;
    };
  };
  ASSERT_TRUE(health.waitFor(
      [](const HealthReader& h) { return h.any && h.last.link == fleetmpc_msg_LINK_OK; }, 20))
      << bridge.log();
  bool joined = true;
  ASSERT_TRUE(peer.waitForStatus(mode(fleetmpc_msg_MODE_TRACKING, &joined, ""), 20)) << serve.log();
  for (int k = 0; k < 2; ++k) {
    std::this_thread::sleep_for(std::chrono::milliseconds(300));  // status samples drained
    const int64_t muted = monotonicNs();
    fake.navdata = FakeArdrone::Navdata::kMute;
    bool down = false;
    EXPECT_TRUE(
        peer.waitForStatus(mode(fleetmpc_msg_MODE_HOVER_STALE, &down, "bridge_link_down"), 5))
        << serve.log() << bridge.log();
    const double d = (monotonicNs() - muted) * 1e-9;
    std::printf("link loss -> planned silent: %.3f s\n", d);
    EXPECT_LT(d, 0.5 + 0.1 + 2 * 0.1 + 0.2) << serve.log();
    // The timeout runs from the last navdata, up to one navdata period (66 ms) before the mute.
    EXPECT_GT(d, 0.5 - 0.066 - 0.005) << "silent before the bridge's telemetry timeout";
    EXPECT_TRUE(fake.pcmds().back().progressive == false) << "the bridge hovers";
    const int64_t back = monotonicNs();
    fake.navdata = FakeArdrone::Navdata::kNormal;
    bool ok = false;
    EXPECT_TRUE(peer.waitForStatus(mode(fleetmpc_msg_MODE_TRACKING, &ok, "bridge_link_ok"), 5))
        << serve.log() << bridge.log();
    const double r = (monotonicNs() - back) * 1e-9;
    std::printf("link back -> planned tracking: %.3f s\n", r);
    EXPECT_LT(r, 0.066 + 0.1 + 2 * 0.1 + 0.2);
    EXPECT_TRUE(waitUntil([&] { return firstPcmdAfter(fake, back, true) > 0; }, 2))
        << "the bridge tracks again";
  }
  EXPECT_TRUE(health.waitFor(
      [](const HealthReader& h) { return h.has(fleetmpc_msg_HEALTH_SOURCE_BRIDGE, "link_lost"); },
      2));
  EXPECT_EQ(bridge.log().find("watchdog: no command"), std::string::npos)
      << "link loss reported as a command watchdog\n"
      << bridge.log();
  // `fleetmpc status` shows the bridge's own events beside the manager's.
  EXPECT_TRUE(waitUntil(
      [&] {
        const std::string l = status.log();
        return l.find("event bridge/link_lost (drone 0): no valid telemetry for 0.") !=
                   std::string::npos &&
               l.find("event bridge_link_down (drone 0)") != std::string::npos;
      },
      3))
      << status.log();
}

// Given serve + mocap + a Tello bridge + a fake Tello tracking (domain 187, shared with the
// Tello square: the BridgeE2E tests run alone), when its state strings stop (link lost towards
// the bridge), then the bridge keeps sending rc 0 0 0 0 (all it can do: the Tello has no hover
// flag) and reports link_lost, and the manager plans it silent until the states return. When the
// Tello stops hearing the bridge (its Wi-Fi lost one way), it lands by itself after its command
// timeout (the SDK's 15 s, 2 s in this fake); the bridge sees it from the state string (`time`,
// the motor seconds, still for 2 s at h 0: landed) and the manager takes it out of the plan
// (grounded) within TelloMotorWatch::kStillS + 1 s (the counter's resolution) + 0.5 s.
TEST_F(BridgeE2E, TelloLinkLossAndLandingByItself) {
  const std::string domain = "187";
  FakeTello::Options o = telloOptions(187);
  o.command_timeout_s = 2.0;
  FakeTello fake(o);
  fake.start();
  Peer peer(187);
  HealthReader health(peer.topics);
  BridgedFleet& fleet = startFleet(domain, telloBridgeArgs(fake, o, domain), 60);
  Process& serve = fleet.serve;
  Process& bridge = fleet.bridge;
  const auto modeIs = [&](uint8_t want) {
    return [want](const fleetmpc_msg_FleetStatus& st) {
      const auto* e = entryFor(st, 0);
      return e && e->mode == want;
    };
  };
  ASSERT_TRUE(health.waitFor(
      [](const HealthReader& h) { return h.any && h.last.link == fleetmpc_msg_LINK_OK; }, 20))
      << bridge.log();
  ASSERT_TRUE(peer.waitForStatus(modeIs(fleetmpc_msg_MODE_TRACKING), 20)) << serve.log();
  // State strings lost: rc 0 0 0 0 on, link_lost, planned silent; back: tracking.
  fake.mute = true;
  EXPECT_TRUE(peer.waitForStatus(modeIs(fleetmpc_msg_MODE_HOVER_STALE), 3))
      << serve.log() << bridge.log();
  const int rc0 = fake.rc_count, zero0 = fake.zero_rc;
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  EXPECT_GE(fake.rc_count - rc0, 5) << "rc keeps going while the link is lost";
  EXPECT_EQ(fake.rc_count - rc0, fake.zero_rc - zero0) << "only rc 0 0 0 0 without telemetry";
  fake.mute = false;
  EXPECT_TRUE(peer.waitForStatus(modeIs(fleetmpc_msg_MODE_TRACKING), 3)) << serve.log();
  EXPECT_TRUE(health.waitFor(
      [](const HealthReader& h) { return h.has(fleetmpc_msg_HEALTH_SOURCE_BRIDGE, "link_lost"); },
      2));
  // The Tello no longer hears the bridge: its own landing, seen by the bridge, grounded.
  fake.deaf = true;
  ASSERT_TRUE(waitUntil([&] { return !fake.airborne; }, 10)) << "the fake's command timeout";
  const int64_t down = monotonicNs();
  EXPECT_EQ(fake.self_landings, 1);
  EXPECT_TRUE(peer.waitForStatus(modeIs(fleetmpc_msg_MODE_GROUNDED), 6))
      << serve.log() << bridge.log();
  const double d = (monotonicNs() - down) * 1e-9;
  std::printf("tello landed by itself -> grounded: %.3f s\n", d);
  EXPECT_LT(d, bridge::TelloMotorWatch::kStillS + 1.0 + 0.5);
  EXPECT_TRUE(health.waitFor(
      [](const HealthReader& h) { return h.last.flying == fleetmpc_msg_FLYING_LANDED; }, 1));
  EXPECT_NE(bridge.log().find("tello: motor time"), std::string::npos) << bridge.log();
}

// Id lists share one parser (parseIdList): a bad item names the option it came from (mocap's
// --body once said --drones), exit 2 before any DDS traffic.
TEST(BridgeCli, BadIdListsNameTheirOption) {
  const std::string fleet = kConfig + "/fleet_paper_square.yaml";
  struct Case {
    std::vector<std::string> args;
    std::string message;
  };
  const std::vector<Case> cases = {
      {{"mocap", "--config", fleet, "--body", "x=rb"},
       "--body: 'x' is not a drone id (expected e.g. 1,3)"},
      {{"mocap", "--config", fleet, "--drones", "0,-1"},
       "--drones: '-1' is not a drone id (expected e.g. 1,3)"},
      {{"sim", "--config", fleet, "--drones", "0,a"},
       "--drones: 'a' is not a drone id (expected e.g. 1,3)"},
      {{"sim", "--config", fleet, "--drones", "7"},
       "--drones: drone 7 is not in the configuration"},
  };
  const fs::path log = fs::temp_directory_path() / "fleetmpc_bridge_cli.log";
  for (const Case& c : cases) {
    std::vector<std::string> args = c.args;
    args.insert(args.begin(), kCli);
    Process p(args, log.string());
    EXPECT_EQ(p.wait(20), 2) << p.log();
    EXPECT_NE(p.log().find(c.message), std::string::npos) << p.log();
  }
}

// service.ros2.cmd_vel_units: si sends the model's velocities (eq. 3 at steady state for the
// tilts: -b/a u; the rates b u); a model without a steady state is refused at load, naming the
// drone.
TEST(Ros2CmdVelUnits, SiScalesByTheModelAndNeedsASteadyState) {
  std::ifstream in(kConfig + "/fleet_paper_square.yaml");
  std::stringstream ss;
  ss << in.rdbuf();
  std::string text = ss.str();
  const std::size_t ros = text.find("  ros2:");
  ASSERT_NE(ros, std::string::npos);
  text = text.substr(0, ros) + "  ros2: {cmd_vel: true, cmd_vel_units: si}\n";
  const service::FleetConfig c = service::parseFleetConfig(text, "si.yaml");
  ASSERT_TRUE(c.service.ros2.cmd_vel_si);
  const Vec4 v = service::cmdVelValues(Vec4(0.5, -0.25, 0.8, 1.0),
                                       c.scenario.drones[0].model.velocity(), true);
  EXPECT_NEAR(v[0], 1.458 / 0.5092 * 0.5, 1e-12);  // m/s
  EXPECT_NEAR(v[1], -1.458 / 0.5092 * 0.25, 1e-12);
  EXPECT_NEAR(v[2], 0.8, 1e-12);  // b_z = 1
  EXPECT_NEAR(v[3], 1.6, 1e-12);  // b_psi = 1.6 rad/s
  EXPECT_EQ(
      service::cmdVelValues(Vec4(0.5, 0, 0, 0), c.scenario.drones[0].model.velocity(), false)[0],
      0.5);
  std::string bad = text;
  bad.replace(bad.find("a_f: -0.5092"), 12, "a_f: 0.0");
  try {
    service::parseFleetConfig(bad, "si.yaml");
    ADD_FAILURE() << "a model without a steady state was accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("cmd_vel_units: si needs a_f < 0"), std::string::npos)
        << e.what();
  }
  std::string unknown = text;
  unknown.replace(unknown.find("cmd_vel_units: si"), 17, "cmd_vel_units: mps");
  EXPECT_THROW(service::parseFleetConfig(unknown, "si.yaml"), ConfigError);
}

}  // namespace
}  // namespace fleetmpc::e2e
