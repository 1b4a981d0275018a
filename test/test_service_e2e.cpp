// End-to-end tests of the DDS service: real `fleetmpc` processes on loopback (ctest label e2e).
// Each test has its own DDS domain, so the tests can run in parallel; every process is started
// with a --duration and is killed by the test's teardown if it outlives it.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "dds_support.hpp"
#include "e2e_support.hpp"
#include "service_config.hpp"

namespace fs = std::filesystem;
using namespace fleetmpc;
using namespace fleetmpc::service;

namespace {

using namespace fleetmpc::e2e;

// One geometry_msgs PoseStamped at (x, y, z), yaw 0, stamped now; dds_write's result.
int writePose(dds_entity_t writer, double x, double y, double z) {
  char frame[] = "world";
  geometry_msgs_msg_dds__PoseStamped_ ps{};
  const int64_t now = wallNs();
  ps.header.stamp.sec = static_cast<int32_t>(now / 1000000000);
  ps.header.stamp.nanosec = static_cast<uint32_t>(now % 1000000000);
  ps.header.frame_id = frame;
  ps.pose.position.x = x;
  ps.pose.position.y = y;
  ps.pose.position.z = z;
  ps.pose.orientation.w = 1.0;
  return dds_write(writer, &ps);
}

class ServiceE2E : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           ("fleetmpc_e2e_" + std::string(info->name()) + "_" + std::to_string(getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    // serve's default target journal goes to the test's folder, never a journal of another run.
    setenv("XDG_STATE_HOME", dir_.c_str(), 1);
  }
  void TearDown() override {
    procs_.clear();  // stops whatever still runs
    if (!HasFailure()) fs::remove_all(dir_);
  }
  Process& start(const std::string& name, std::vector<std::string> args) {
    args.insert(args.begin(), kCli);
    procs_.push_back(std::make_unique<Process>(args, (dir_ / (name + ".log")).string()));
    return *procs_.back();
  }
  std::string writeFile(const std::string& name, const std::string& text) {
    const fs::path p = dir_ / name;
    std::ofstream(p) << text;
    return p.string();
  }
  /// fleet_paper_square.yaml with the ROS 2 pose input and cmd_vel (prefix drone), in the test's
  /// folder; empty when the file has no ros2 key to replace.
  std::string rosFleet() {
    std::ifstream in(kConfig + "/fleet_paper_square.yaml");
    std::stringstream ss;
    ss << in.rdbuf();
    const std::string text = ss.str();
    const std::size_t ros = text.find("  ros2:");
    if (ros == std::string::npos) return "";
    return writeFile("ros.yaml", text.substr(0, ros) +
                                     "  ros2: {cmd_vel: true, pose_input: true, prefix: drone}\n");
  }
  /// The restart of the safety issue, once (tools/restart_loss.sh repeats it): a target confirmed
  /// by `fleetmpc target`, the manager killed (SIGKILL) right after, a new manager on the same
  /// journal; its reference for drone 0 is that target again within 3 s and the drone arrives.
  void restartKeepsConfirmedTarget(int domain, const Vec3& goal);
  fs::path dir_;
  std::vector<std::unique_ptr<Process>> procs_;
};

const fleetmpc_msg_TargetAck* ackFor(const fleetmpc_msg_FleetStatus& st, uint32_t id) {
  for (uint32_t i = 0; i < st.target_acks._length; ++i) {
    if (st.target_acks._buffer[i].drone_id == id) return &st.target_acks._buffer[i];
  }
  return nullptr;
}

}  // namespace

// Given the paper's square over DDS in lock-step (sim --lockstep publishes the state of update k
// stamped k * dt and waits for the command computed from it; serve --lockstep updates on it;
// the mission is scheduled on that simulated clock), when it is recorded, then every update
// matches `fleetmpc run config/paper_square.yaml` within 5 cm. Lock-step removes the wall-clock
// jitter (state age, command delay, target switch times) that real-time runs cannot repeat.
TEST_F(ServiceE2E, LockstepPaperSquareMatchesRun) {
  const std::string domain = "60";
  const std::string fleet = kConfig + "/fleet_paper_square.yaml";
  Process& run = start("run", {"run", kConfig + "/paper_square.yaml", "--out",
                               (dir_ / "run").string(), "--no-plots", "--quiet"});
  Process& serve = start(
      "serve", {"serve", "--config", fleet, "--domain", domain, "--lockstep", "--duration", "120"});
  Process& mission = start("mission", {"mission", kConfig + "/missions/paper_square.yaml",
                                       "--domain", domain, "--t0", "0", "--duration", "120"});
  Process& record = start("record", {"record", "--domain", domain, "--out", (dir_ / "rec").string(),
                                     "--updates", "350", "--duration", "120"});
  std::this_thread::sleep_for(std::chrono::seconds(2));  // the schedule reaches the manager first
  Process& sim = start(
      "sim", {"sim", "--config", fleet, "--domain", domain, "--lockstep", "--duration", "35"});
  ASSERT_EQ(sim.wait(90), 0) << sim.log();
  ASSERT_EQ(record.wait(30), 0) << record.log();
  ASSERT_EQ(run.wait(60), 0) << run.log();
  mission.stop();
  EXPECT_EQ(serve.stop(), 0) << serve.log();

  const auto expected = readTrajectory(dir_ / "run" / "trajectory.csv");
  const auto got = readTrajectory(dir_ / "rec" / "trajectory.csv");
  ASSERT_EQ(expected.size(), 350u);
  ASSERT_EQ(got.size(), expected.size());
  double worst = 0.0;
  for (const auto& [key, e] : expected) {
    const auto it = got.find(key);
    ASSERT_NE(it, got.end()) << "update at " << key.first << " ms missing";
    const Row& g = it->second;
    const double d = std::hypot(g.x - e.x, g.y - e.y, g.z - e.z);
    worst = std::max(worst, d);
    EXPECT_LT(d, 0.05) << "t = " << key.first << " ms";
    EXPECT_DOUBLE_EQ(g.ref_x, e.ref_x) << "t = " << key.first << " ms";
    EXPECT_DOUBLE_EQ(g.ref_y, e.ref_y) << "t = " << key.first << " ms";
  }
  std::printf("lock-step DDS vs run: worst position difference %.3g m\n", worst);
  EXPECT_TRUE(fs::exists(dir_ / "rec" / "summary.json"));
}

// Given four simulated drones in real time (100 Hz states, 10 Hz control), when they swap
// diagonal corners, then every drone arrives (5 cm) and no pair comes closer than d - 0.02 m.
TEST_F(ServiceE2E, RealtimeSwap4ArrivesApart) {
  const std::string domain = "61";
  const std::string fleet = kConfig + "/fleet_swap4.yaml";
  Process& serve =
      start("serve", {"serve", "--config", fleet, "--domain", domain, "--duration", "40"});
  Process& sim = start("sim", {"sim", "--config", fleet, "--domain", domain, "--duration", "40"});
  Process& record = start("record", {"record", "--domain", domain, "--out", (dir_ / "rec").string(),
                                     "--updates", "150", "--duration", "40"});
  std::this_thread::sleep_for(std::chrono::seconds(1));
  Process& mission = start("mission", {"mission", kConfig + "/missions/swap4.yaml", "--domain",
                                       domain, "--duration", "3"});
  ASSERT_EQ(record.wait(60), 0) << record.log();
  mission.stop();
  sim.stop();
  serve.stop();

  const double d_des = 1.0;  // fleet_swap4.yaml pair_avoidance.d
  const FlightSummary flight = summarizeFlight(readTrajectory(dir_ / "rec" / "trajectory.csv"));
  const double min_sep = flight.min_separation;
  const std::map<int, Row>& last = flight.last;
  ASSERT_EQ(last.size(), 4u);
  for (const auto& [id, r] : last) {
    EXPECT_NEAR(r.ref_x, -r.x, 4.1) << "sanity";
    const double err = std::hypot(r.x - r.ref_x, r.y - r.ref_y, r.z - r.ref_z);
    EXPECT_LT(err, 0.05) << "drone " << id << " did not arrive";
    EXPECT_GT(std::abs(r.ref_x) + std::abs(r.ref_y), 3.9)
        << "drone " << id << " has no swap target";
  }
  std::printf("swap4 over DDS: min separation %.3f m (d_des %.2f)\n", min_sep, d_des);
  EXPECT_GE(min_sep, d_des - 0.02);
}

// Given a malformed fleet configuration, serve and sim stop with exit code 2 and name the key.
TEST_F(ServiceE2E, MalformedFleetConfigExitsTwo) {
  std::ifstream in(kConfig + "/fleet_paper_square.yaml");
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string bad = writeFile("bad.yaml", ss.str() + "  watchdgo: 1\n");
  for (const char* cmd : {"serve", "sim"}) {
    Process& p = start(cmd, {cmd, "--config", bad, "--domain", "62", "--duration", "5"});
    EXPECT_EQ(p.wait(20), 2) << p.log();
    EXPECT_NE(p.log().find("bad.yaml: service.watchdgo: unknown key"), std::string::npos)
        << p.log();
  }
  Process& missing = start("missing", {"serve", "--config", (dir_ / "nope.yaml").string()});
  EXPECT_EQ(missing.wait(20), 2) << missing.log();
  EXPECT_NE(missing.log().find("cannot open"), std::string::npos) << missing.log();
}

// Given a bad --pos, `fleetmpc target` exits 2 naming --pos and the text.
TEST_F(ServiceE2E, BadTargetPositionExitsTwo) {
  Process& p = start("target", {"target", "--drone", "0", "--pos", "1,two,3", "--domain", "62"});
  EXPECT_EQ(p.wait(20), 2) << p.log();
  EXPECT_NE(p.log().find("--pos: expected x,y,z or x,y,z,yaw"), std::string::npos) << p.log();
  EXPECT_NE(p.log().find("'1,two,3'"), std::string::npos) << p.log();
}

TEST_F(ServiceE2E, RealtimePlacementOnAMissingCpuExitsTwo) {
  Process& p = start("serve", {"serve", "--config", kConfig + "/fleet_paper_square.yaml",
                               "--domain", "69", "--cpu", "4096", "--duration", "5"});
  EXPECT_EQ(p.wait(20), 2) << p.log();
  EXPECT_NE(p.log().find("--cpu 4096: not a CPU this process may use"), std::string::npos)
      << p.log();
}

// Given a running manager, when a target for a drone it does not know arrives, then the status
// carries an unknown_drone event and the manager keeps running.
TEST_F(ServiceE2E, TargetForUnknownDroneIsAStatusEntry) {
  const std::string domain = "63";
  const std::string fleet = kConfig + "/fleet_paper_square.yaml";
  Process& serve =
      start("serve", {"serve", "--config", fleet, "--domain", domain, "--duration", "40"});
  Process& sim = start("sim", {"sim", "--config", fleet, "--domain", domain, "--duration", "40"});
  Peer peer(63);
  ASSERT_TRUE(peer.waitForStatus([](const auto& st) { return st.drones._length == 1; }, 15));
  Process& target =
      start("target", {"target", "--drone", "42", "--pos", "1,2,3", "--domain", domain});
  bool seen = false, rejected = false;
  EXPECT_TRUE(peer.waitForStatus(
      [&](const auto& st) {
        seen = seen || hasEvent(st, "unknown_drone", 42);
        const auto* a = ackFor(st, 42);
        rejected = rejected || (a && !a->accepted && std::string(a->code) == "unknown_drone");
        return seen && rejected;
      },
      10));
  EXPECT_TRUE(rejected) << "no rejecting ack for drone 42";
  // The manager's ack rejects it: `target` exits 1 naming the reason (it exited 0 before acks).
  EXPECT_EQ(target.wait(20), 1) << target.log();
  EXPECT_NE(target.log().find("for drone 42 rejected: unknown_drone: target (1.00, 2.00, 3.00) "
                              "for a drone not in the fleet"),
            std::string::npos)
      << target.log();
  // Still controlling drone 0.
  EXPECT_TRUE(peer.waitForStatus([](const auto& st) { return entryFor(st, 0) != nullptr; }, 5));
  EXPECT_EQ(sim.wait(0.1), -1) << "sim died";
  EXPECT_EQ(serve.stop(), 0) << serve.log();
}

// Given serve + sim on config/fleet_swap4.yaml (arena x, y in [-3.5, 3.5], z in [0, 3], margin
// 0.3), when targets under the floor and beyond a wall arrive for drone 1 (the safety issue's
// (-2, -2, -50) and (99, 99, 99)), then the status carries target_rejected events naming the floor
// and the arena face, drone 1 keeps its previous reference (where it joined) and stays above
// z = 0.5; `fleetmpc target` exits 1 naming the arena as the reason (not "no fleet manager").
TEST_F(ServiceE2E, TargetsOutsideTheArenaAreRejected) {
  const std::string domain = "90";
  const std::string fleet = kConfig + "/fleet_swap4.yaml";
  Process& serve =
      start("serve", {"serve", "--config", fleet, "--domain", domain, "--duration", "40"});
  Process& sim = start("sim", {"sim", "--config", fleet, "--domain", domain, "--duration", "40"});
  Peer peer(90);
  Vec3 ref0 = Vec3::Constant(std::numeric_limits<double>::quiet_NaN());
  ASSERT_TRUE(peer.waitForStatus(
      [&](const auto& st) {
        const fleetmpc_msg_DroneStatusEntry* e = entryFor(st, 1);
        if (st.drones._length != 4 || !e) return false;
        ref0 = Vec3(e->ref[0], e->ref[1], e->ref[2]);  // where it joined, (-2, -2, 1)
        return true;
      },
      15));
  EXPECT_LT((ref0 - Vec3(-2, -2, 1)).norm(), 0.05);
  auto rejected = [](const fleetmpc_msg_FleetStatus& st, const std::string& needle) {
    for (uint32_t i = 0; i < st.events._length; ++i) {
      const auto& e = st.events._buffer[i];
      if (std::string(e.code) == "target_rejected" && e.drone_id == 1 &&
          std::string(e.text).find(needle) != std::string::npos) {
        return true;
      }
    }
    return false;
  };
  Process& floor =
      start("target_floor", {"target", "--drone", "1", "--pos", "-2,-2,-50", "--domain", domain});
  EXPECT_TRUE(peer.waitForStatus(
      [&](const auto& st) {
        return rejected(st, "z = -50 below the arena floor 0.3 (arena.min z 0 + margin 0.3)");
      },
      15));
  EXPECT_EQ(floor.wait(15), 1) << floor.log();
  EXPECT_NE(floor.log().find("rejected: arena: z = -50 below the arena floor"), std::string::npos)
      << floor.log();
  Process& far =
      start("target_far", {"target", "--drone", "1", "--pos", "99,99,99", "--domain", domain});
  EXPECT_TRUE(peer.waitForStatus(
      [&](const auto& st) {
        return rejected(st, "x = 99 beyond arena max x 3.2 (arena.max x 3.5 - margin 0.3)");
      },
      15));
  EXPECT_EQ(far.wait(15), 1) << far.log();
  EXPECT_NE(far.log().find("rejected: arena: x = 99 beyond arena max x"), std::string::npos)
      << far.log();
  // For 3 s: the reference is still where drone 1 joined, and it flies well above the floor.
  const int64_t end = monotonicNs() + 3'000'000'000LL;
  int statuses = 0;
  double min_z = std::numeric_limits<double>::infinity(), max_ref_error = 0.0;
  while (monotonicNs() < end) {
    peer.waitForStatus(
        [&](const auto& st) {
          const fleetmpc_msg_DroneStatusEntry* e = entryFor(st, 1);
          if (!e) return false;
          ++statuses;
          min_z = std::min(min_z, e->state[2]);
          max_ref_error =
              std::max(max_ref_error, (Vec3(e->ref[0], e->ref[1], e->ref[2]) - ref0).norm());
          return true;
        },
        0.5);
  }
  EXPECT_GT(statuses, 10);
  EXPECT_LT(max_ref_error, 1e-9) << "the rejected targets replaced the reference";
  EXPECT_GT(min_z, 0.5);
  EXPECT_EQ(sim.wait(0.1), -1) << "sim died";
  EXPECT_EQ(serve.stop(), 0) << serve.log();
}

// Given states written by hand for drone 0 of config/fleet_paper_square.yaml (arena z in [0, 3]),
// when the drone goes under the floor for three samples and comes back, then the status carries
// one outside_arena event naming the floor and then one inside_arena event, and the drone is
// still controlled (it stays in the status, tracking) throughout.
TEST_F(ServiceE2E, StatesOutsideTheArenaFlagTheDroneOnce) {
  const std::string domain = "91";
  Process& serve = start("serve", {"serve", "--config", kConfig + "/fleet_paper_square.yaml",
                                   "--domain", domain, "--duration", "40"});
  Peer peer(91);
  Entity writer = makeStateEndpoint(peer.topics.participant, peer.topics.state, Role::kWriter);
  ASSERT_TRUE(waitForMatch(writer, 1, 15));
  ASSERT_TRUE(waitForMatch(peer.status_reader, 1, 15));
  std::this_thread::sleep_for(std::chrono::milliseconds(500));  // the manager's reader matched
  uint64_t seq = 0;
  auto write = [&](double z) {
    fleetmpc_msg_DroneState s{};
    s.drone_id = 0;
    s.seq = ++seq;
    s.stamp_ns = wallNs();
    s.x = -1;
    s.y = 1;
    s.z = z;
    ASSERT_GE(dds_write(writer, &s), 0);
  };
  write(1.0);
  ASSERT_TRUE(peer.waitForStatus([](const auto& st) { return entryFor(st, 0) != nullptr; }, 10));
  int outside = 0, inside = 0, tracking = 0;
  std::string text;
  auto count = [&](const fleetmpc_msg_FleetStatus& st) {
    for (uint32_t i = 0; i < st.events._length; ++i) {
      const auto& e = st.events._buffer[i];
      if (e.drone_id != 0) continue;
      if (std::string(e.code) == "outside_arena") {
        ++outside;
        text = e.text;
      }
      inside += std::string(e.code) == "inside_arena";
    }
    const auto* e = entryFor(st, 0);
    tracking += e && e->mode == fleetmpc_msg_MODE_TRACKING;
  };
  for (double z : {-0.2, -0.3, -0.25}) {  // spaced: the reader keeps the last sample per drone
    write(z);
    peer.waitForStatus([&](const auto& st) { return count(st), false; }, 0.15);
  }
  write(1.0);
  EXPECT_TRUE(peer.waitForStatus([&](const auto& st) { return count(st), inside > 0; }, 10));
  peer.waitForStatus([&](const auto& st) { return count(st), false; }, 0.3);
  EXPECT_EQ(outside, 1);
  EXPECT_EQ(inside, 1);
  EXPECT_EQ(text, "z = -0.2 below the arena floor 0");
  EXPECT_GT(tracking, 3);
  EXPECT_EQ(serve.stop(), 0) << serve.log();
}

// Given states written by hand, when one has a sequence number older than the last, then it is
// discarded and counted; a NaN state is rejected with a status event.
TEST_F(ServiceE2E, OldSequenceDiscardedAndNaNRejected) {
  const std::string domain = "64";
  Process& serve = start("serve", {"serve", "--config", kConfig + "/fleet_paper_square.yaml",
                                   "--domain", domain, "--duration", "40"});
  Peer peer(64);
  Entity writer = makeStateEndpoint(peer.topics.participant, peer.topics.state, Role::kWriter);
  ASSERT_TRUE(waitForMatch(writer, 1, 15));
  ASSERT_TRUE(waitForMatch(peer.status_reader, 1, 15));
  // Best effort: the manager's reader must have matched this writer too, or sample 10 is lost
  // (discovery completes on each side separately). Exact counts below need every sample.
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  auto write = [&](uint64_t seq, double x) {
    fleetmpc_msg_DroneState s{};
    s.drone_id = 0;
    s.seq = seq;
    s.stamp_ns = wallNs();
    s.x = x;
    s.y = 1;
    s.z = 1;
    ASSERT_GE(dds_write(writer, &s), 0);
  };
  write(10, -1.0);
  ASSERT_TRUE(peer.waitForStatus([](const auto& st) { return entryFor(st, 0) != nullptr; }, 10));
  // Spaced: the manager's reader keeps the last sample per drone (keep last 1), so a burst
  // would show it only the newest.
  const auto gap = std::chrono::milliseconds(100);
  write(5, 3.0);  // older: must not move the drone to x = 3
  std::this_thread::sleep_for(gap);
  write(11, NAN);
  std::this_thread::sleep_for(gap);
  write(12, -1.0);  // fresh again, so the drone stays in the status on a loaded machine
  bool ok = false;
  EXPECT_TRUE(peer.waitForStatus(
      [&](const auto& st) {
        const auto* e = entryFor(st, 0);
        ok = e && e->discarded_old_seq == 1 && e->rejected_samples == 1 && e->state[0] == -1.0;
        return ok;
      },
      10));
  bool rejected_event = false;
  write(13, std::numeric_limits<double>::infinity());
  EXPECT_TRUE(peer.waitForStatus(
      [&](const auto& st) { return rejected_event = hasEvent(st, "state_rejected", 0); }, 10));
  EXPECT_EQ(serve.stop(), 0) << serve.log();
}

// Given serve and a test writer that floods it with 20 000 NaN states of drone 0 in about 4 s,
// when serve stops, then its stderr stays below 4 kB: a few state_rejected lines a second and
// one summary line per second counting the rest (the security issue: 22.6 MB of log lines).
TEST_F(ServiceE2E, FloodOfBadSamplesKeepsTheLogSmall) {
  Process& serve = start("serve", {"serve", "--config", kConfig + "/fleet_paper_square.yaml",
                                   "--domain", "150", "--duration", "30", "--no-journal"});
  Peer peer(150);
  Entity writer = makeStateEndpoint(peer.topics.participant, peer.topics.state, Role::kWriter);
  ASSERT_TRUE(waitForMatch(writer, 1, 15));
  ASSERT_TRUE(waitForMatch(peer.status_reader, 1, 15));
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  auto write = [&](uint64_t seq, double x) {
    fleetmpc_msg_DroneState s{};
    s.drone_id = 0;
    s.seq = seq;
    s.stamp_ns = wallNs();
    s.x = x;
    s.z = 1;
    ASSERT_GE(dds_write(writer, &s), 0);
  };
  write(1, 0.0);  // the drone joins, so that its status entry counts the rejected samples
  ASSERT_TRUE(peer.waitForStatus([](const auto& st) { return entryFor(st, 0) != nullptr; }, 10));
  // Every 50th sample valid: the drone stays in the fleet.
  for (uint64_t seq = 2; seq <= 20001; ++seq) {
    write(seq, seq % 50 == 0 ? 0.0 : NAN);
    if (seq % 10 == 0) std::this_thread::sleep_for(std::chrono::microseconds(2000));
  }
  // The manager saw a flood (it keeps the last sample per drone: not all 20 000).
  uint32_t rejected = 0;
  peer.waitForStatus(
      [&](const auto& st) {
        if (const auto* e = entryFor(st, 0)) rejected = std::max(rejected, e->rejected_samples);
        return rejected >= 200;
      },
      10);
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));  // the last window's summary
  EXPECT_EQ(serve.stop(), 0);
  const std::string log = serve.log();
  RecordProperty("rejected_samples", static_cast<int>(rejected));
  RecordProperty("log_bytes", static_cast<int>(log.size()));
  EXPECT_GE(rejected, 200u) << log;
  EXPECT_LT(log.size(), 4096u) << log;
  EXPECT_NE(log.find("more state_rejected events for drone 0 in the last"), std::string::npos)
      << log;
}

// Given serve alone on its domain, when 100 000 malformed RTPS datagrams (an RTPS header, then
// random bytes) arrive on loopback at its unicast discovery and data ports (7410 + 250 domain + 2 i
// and + 1, participant index i = 0, 1), then Cyclone's "malformed packet" warnings reach stderr
// through the limiter: a few a second and a summary, well below 8 kB (22.6 MB before).
TEST_F(ServiceE2E, GarbageDatagramsKeepTheLogSmall) {
  const int domain = 152;
  Process& serve =
      start("serve", {"serve", "--config", kConfig + "/fleet_paper_square.yaml", "--domain",
                      std::to_string(domain), "--duration", "30", "--no-journal"});
  std::this_thread::sleep_for(std::chrono::seconds(2));
  const int fd = socket(AF_INET, SOCK_DGRAM, 0);
  ASSERT_GE(fd, 0);
  std::mt19937 rng(3);
  unsigned char packet[64] = {'R', 'T', 'P', 'S', 2, 1, 1, 0x10};
  for (int i = 0; i < 25000; ++i) {
    for (int port = 7410 + 250 * domain; port < 7414 + 250 * domain; ++port) {
      for (std::size_t b = 8; b < sizeof packet; ++b) packet[b] = static_cast<unsigned char>(rng());
      sockaddr_in to{};
      to.sin_family = AF_INET;
      to.sin_port = htons(static_cast<uint16_t>(port));
      to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
      sendto(fd, packet, sizeof packet, 0, reinterpret_cast<const sockaddr*>(&to), sizeof to);
    }
    if (i % 100 == 0) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  close(fd);
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  EXPECT_EQ(serve.stop(), 0);
  const std::string log = serve.log();
  RecordProperty("log_bytes", static_cast<int>(log.size()));
  EXPECT_LT(log.size(), 8192u) << log.substr(0, 4096);
  EXPECT_NE(log.find("more dds_"), std::string::npos) << log.substr(0, 4096);
}

// Given the ROS 2 option, when a plain DDS writer publishes geometry_msgs PoseStamped on
// rt/drone0/pose, then the manager flies drone 0 from those poses and a plain reader receives
// geometry_msgs Twist on rt/drone0/cmd_vel pointing towards the target.
TEST_F(ServiceE2E, Ros2PoseInAndTwistOut) {
  const std::string domain = "65";
  const std::string fleet = rosFleet();
  ASSERT_FALSE(fleet.empty());
  Process& serve =
      start("serve", {"serve", "--config", fleet, "--domain", domain, "--duration", "40"});
  Peer peer(65);
  const dds_entity_t p = peer.topics.participant;
  Entity pose_topic(dds_create_topic(p, &geometry_msgs_msg_dds__PoseStamped__desc, "rt/drone0/pose",
                                     nullptr, nullptr));
  Entity twist_topic(dds_create_topic(p, &geometry_msgs_msg_dds__Twist__desc, "rt/drone0/cmd_vel",
                                      nullptr, nullptr));
  Entity pose_writer(dds_create_writer(p, pose_topic, nullptr, nullptr));  // default QoS: reliable
  Entity twist_reader(dds_create_reader(p, twist_topic, nullptr, nullptr));  // default: best effort
  ASSERT_GT(pose_writer.get(), 0);
  ASSERT_GT(twist_reader.get(), 0);
  ASSERT_TRUE(waitForMatch(pose_writer, 1, 15));
  ASSERT_TRUE(waitForMatch(twist_reader, 1, 15));
  // Target 2 m ahead in x (yaw 0): u_f must go positive.
  Process& target =
      start("target", {"target", "--drone", "0", "--pos", "1,1,1,0", "--domain", domain});
  ASSERT_EQ(target.wait(20), 0) << target.log();
  double got_u_f = 0.0;
  int twists = 0;
  for (int k = 0; k < 100 && twists < 5; ++k) {
    ASSERT_GE(writePose(pose_writer, -1.0, 1.0, 1.0), 0);
    dds_sleepfor(DDS_MSECS(20));
    void* samples[4] = {nullptr};
    dds_sample_info_t infos[4];
    const int n = dds_take(twist_reader, samples, infos, 4, 4);
    for (int i = 0; i < n; ++i) {
      if (!infos[i].valid_data) continue;
      got_u_f = static_cast<const geometry_msgs_msg_dds__Twist_*>(samples[i])->linear.x;
      ++twists;
    }
    if (n > 0) dds_return_loan(twist_reader, samples, n);
  }
  EXPECT_GE(twists, 5);
  EXPECT_GT(got_u_f, 0.1) << "cmd_vel linear.x (u_f) should push towards x = 1";
  EXPECT_TRUE(peer.waitForStatus(
      [](const auto& st) {
        const auto* e = entryFor(st, 0);
        return e && e->state[0] == -1.0 && e->state[1] == 1.0;
      },
      5));
  EXPECT_EQ(serve.stop(), 0) << serve.log();
}

// Given the ROS 2 pose input and a drone tracking on one pose writer, when a second writer
// publishes poses for the same drone (two motion-capture bodies mapped to one id), then the
// manager raises duplicate_writer, holds the drone (HOLD_DUPLICATE), never takes the second
// source's position as the drone's, and tracks again once the second writer is silent for
// state_timeout (1 s).
TEST_F(ServiceE2E, Ros2SecondPoseWriterIsAlarmedAndNeverFlownOn) {
  const std::string domain = "75";
  const std::string fleet = rosFleet();
  ASSERT_FALSE(fleet.empty());
  Process& serve =
      start("serve", {"serve", "--config", fleet, "--domain", domain, "--duration", "40"});
  Peer peer(75);
  const dds_entity_t p = peer.topics.participant;
  Entity pose_topic(dds_create_topic(p, &geometry_msgs_msg_dds__PoseStamped__desc, "rt/drone0/pose",
                                     nullptr, nullptr));
  Entity first(dds_create_writer(p, pose_topic, nullptr, nullptr));
  Entity second(dds_create_writer(p, pose_topic, nullptr, nullptr));
  ASSERT_TRUE(waitForMatch(first, 1, 15));
  ASSERT_TRUE(waitForMatch(second, 1, 15));
  std::atomic<bool> running{true}, intruding{false};
  std::thread poses([&] {
    while (running) {
      for (const bool from_second : {false, true}) {
        if (from_second && !intruding) continue;
        // The second body is 3 m away.
        writePose(from_second ? second : first, from_second ? 2.0 : -1.0, 1.0, 1.0);
      }
      dds_sleepfor(DDS_MSECS(20));
    }
  });
  const bool tracking = peer.waitForStatus(
      [](const auto& st) {
        const auto* e = entryFor(st, 0);
        return e && e->mode == fleetmpc_msg_MODE_TRACKING && st.updates >= 10;
      },
      15);
  EXPECT_TRUE(tracking) << serve.log();
  intruding = true;
  bool alarm = false, held = false;
  double farthest = -1.0;
  peer.waitForStatus(
      [&](const auto& st) {
        alarm = alarm || hasEvent(st, "duplicate_writer", 0);
        if (const auto* e = entryFor(st, 0)) {
          held = held || e->mode == fleetmpc_msg_MODE_HOLD_DUPLICATE;
          farthest = std::max(farthest, e->state[0]);
        }
        return false;  // two seconds of both writers
      },
      2);
  intruding = false;
  EXPECT_TRUE(alarm) << serve.log();
  EXPECT_TRUE(held);
  EXPECT_LT(farthest, -0.9) << "the second source's position (x = 2) was taken as the drone's";
  bool resolved = false;
  EXPECT_TRUE(peer.waitForStatus(
      [&](const auto& st) {
        resolved = resolved || hasEvent(st, "duplicate_resolved", 0);
        const auto* e = entryFor(st, 0);
        return resolved && e && e->mode == fleetmpc_msg_MODE_TRACKING;
      },
      5))
      << serve.log();
  running = false;
  poses.join();
  EXPECT_EQ(serve.stop(), 0) << serve.log();
}

// Given a flying drone, when its simulator freezes (SIGSTOP), then the drone is first commanded
// to hover (stale state), then is lost (liveliness lost / timeout) but stays in the status (an
// obstacle for the others, commanded to hover); when it resumes, it is found and tracks again.
TEST_F(ServiceE2E, FrozenDroneHoversIsLostAndIsFound) {
  const std::string domain = "66";
  const std::string fleet = kConfig + "/fleet_paper_square.yaml";
  Process& serve =
      start("serve", {"serve", "--config", fleet, "--domain", domain, "--duration", "40"});
  Process& sim = start("sim", {"sim", "--config", fleet, "--domain", domain, "--duration", "40"});
  Peer peer(66);
  ASSERT_TRUE(peer.waitForStatus([](const auto& st) { return entryFor(st, 0) != nullptr; }, 15));
  sim.signal(SIGSTOP);
  EXPECT_TRUE(peer.waitForStatus(
      [](const auto& st) {
        const auto* e = entryFor(st, 0);
        return e && e->mode == fleetmpc_msg_MODE_HOVER_STALE && e->command[0] == 0.0;
      },
      5));
  EXPECT_TRUE(peer.waitForStatus([](const auto& st) { return hasEvent(st, "lost", 0); }, 5));
  EXPECT_TRUE(peer.waitForStatus(
      [](const auto& st) {
        const auto* e = entryFor(st, 0);
        return e && e->mode == fleetmpc_msg_MODE_LOST;
      },
      2));
  sim.signal(SIGCONT);
  EXPECT_TRUE(peer.waitForStatus(
      [](const auto& st) {
        const auto* e = entryFor(st, 0);
        return e && e->mode == fleetmpc_msg_MODE_TRACKING;
      },
      10));
  EXPECT_EQ(serve.stop(), 0) << serve.log();
}

// Given serve and sim flying drone 0, when the manager itself is stopped (SIGSTOP) for 1.5 s,
// longer than the drivers' liveliness lease, then on SIGCONT it says so once (event
// manager_stalled with the stall's length), before the lost/found its own stall causes, and the
// drone is tracked again.
TEST_F(ServiceE2E, StoppedManagerSaysItStalled) {
  const std::string domain = "74";
  const std::string fleet = kConfig + "/fleet_paper_square.yaml";
  Process& serve =
      start("serve", {"serve", "--config", fleet, "--domain", domain, "--duration", "30"});
  Process& sim = start("sim", {"sim", "--config", fleet, "--domain", domain, "--duration", "30"});
  Peer peer(74);
  ASSERT_TRUE(peer.waitForStatus([](const auto& st) { return entryFor(st, 0) != nullptr; }, 15));
  serve.signal(SIGSTOP);
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  serve.signal(SIGCONT);
  const auto tracking = [](const auto& st) {
    const auto* e = entryFor(st, 0);
    return e && e->mode == fleetmpc_msg_MODE_TRACKING && st.stamp_ns > 0;
  };
  EXPECT_TRUE(peer.waitForStatus(tracking, 10)) << serve.log();
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  const std::string log = serve.log();
  const auto at = log.find("manager_stalled: its loop stalled 1.");
  EXPECT_NE(at, std::string::npos) << log;
  EXPECT_EQ(log.find("manager_stalled", at + 1), std::string::npos) << "said once\n" << log;
  const auto lost = log.find("drone 0: lost:");
  if (lost != std::string::npos) {
    EXPECT_LT(at, lost) << log;
  }
  EXPECT_EQ(sim.wait(0.1), -1) << "sim died";
}

// Given twenty simulated drones on a circle in real time (100 Hz states, 10 Hz control), when
// every drone flies to its antipodal point (config/missions/circle20.yaml, all paths through the
// centre), then over 60 s of flight the manager misses no deadline, every drone arrives (0.1 m)
// and no pair comes closer than d - 0.02 m (from every FleetStatus the test receives).
TEST_F(ServiceE2E, RealtimeCircle20NoDeadlineMiss) {
  const std::string domain = "67";
  const std::string fleet = kConfig + "/fleet_circle20.yaml";
  const double flight_s = 60.0;
  const double d_des = 1.0;  // fleet_circle20.yaml pair_avoidance.d
  Peer peer(67);
  Process& serve =
      start("serve", {"serve", "--config", fleet, "--domain", domain, "--duration", "110"});
  Process& sim = start("sim", {"sim", "--config", fleet, "--domain", domain, "--duration", "110"});
  uint64_t joined_misses = 0, joined_updates = 0;
  ASSERT_TRUE(peer.waitForStatus(
      [&](const auto& st) {
        joined_misses = st.deadline_misses;
        joined_updates = st.updates;
        return st.drones._length == 20;
      },
      20))
      << serve.log();
  Process& mission = start("mission", {"mission", kConfig + "/missions/circle20.yaml", "--domain",
                                       domain, "--duration", "3"});
  // From here on: 60 s of flight, i.e. 600 updates, every one checked.
  const uint64_t last_update = joined_updates + static_cast<uint64_t>(flight_s * 10.0);
  double min_sep = 1e9, max_solve_us = 0.0;
  uint64_t seen = 0, final_misses = 0, final_updates = 0;
  std::map<uint32_t, std::pair<Vec6, Vec6>> last;  // drone: (state, ref)
  std::vector<double> pos;
  const bool done = peer.waitForStatus(
      [&](const auto& st) {
        if (st.updates <= joined_updates) return false;
        ++seen;
        final_misses = st.deadline_misses;
        final_updates = st.updates;
        max_solve_us = std::max(max_solve_us, st.solve_us);
        for (uint32_t i = 0; i < st.drones._length; ++i) {
          const auto& a = st.drones._buffer[i];
          Vec6 x, r;
          for (int k = 0; k < 6; ++k) x[k] = a.state[k];
          r << a.ref[0], a.ref[1], a.ref[2], a.ref[3], 0.0, 0.0;
          last[a.drone_id] = {x, r};
          for (uint32_t j = i + 1; j < st.drones._length; ++j) {
            const auto& b = st.drones._buffer[j];
            min_sep = std::min(min_sep, std::hypot(a.state[0] - b.state[0], a.state[1] - b.state[1],
                                                   a.state[2] - b.state[2]));
          }
        }
        return st.updates >= last_update;
      },
      flight_s + 20.0);
  mission.stop();
  sim.stop();
  EXPECT_EQ(serve.stop(), 0);
  const std::string serve_log = serve.log();
  const std::size_t summary = serve_log.find("serve: ");
  std::printf(
      "circle20 over DDS: %llu status samples of %llu updates; deadline misses %llu "
      "(%llu before the mission); max solve %.0f us; min separation %.3f m (d_des %.2f)\n"
      "  %s",
      static_cast<unsigned long long>(seen),
      static_cast<unsigned long long>(final_updates - joined_updates),
      static_cast<unsigned long long>(final_misses), static_cast<unsigned long long>(joined_misses),
      max_solve_us, min_sep, d_des,
      summary == std::string::npos ? "(no serve summary)\n" : serve_log.substr(summary).c_str());
  ASSERT_TRUE(done) << "no FleetStatus of update " << last_update << "\n" << serve_log;
  // Reliable, keep-all status reader: the test saw every update of the flight.
  EXPECT_EQ(seen, final_updates - joined_updates);
  EXPECT_EQ(final_misses - joined_misses, 0u) << "deadline misses during the flight\n" << serve_log;
  ASSERT_EQ(last.size(), 20u);
  const Scenario sc = loadFleetConfig(fleet).scenario;
  double worst_arrival = 0.0;
  for (const DroneSpec& d : sc.drones) {
    const auto it = last.find(static_cast<uint32_t>(d.id));
    ASSERT_NE(it, last.end()) << "drone " << d.id << " missing at the end";
    const Vec6& x = it->second.first;
    const Vec6& ref = it->second.second;
    const Vec3 goal = d.targets.back().state.head<3>();
    EXPECT_LT((ref.head<3>() - goal).norm(), 1e-9) << "drone " << d.id << " has no mission target";
    EXPECT_LT((x.head<3>() - goal).norm(), 0.1) << "drone " << d.id << " did not arrive";
    worst_arrival = std::max(worst_arrival, (x.head<3>() - goal).norm());
  }
  std::printf("circle20 over DDS: worst distance to the target after %.0f s: %.3g m\n", flight_s,
              worst_arrival);
  EXPECT_GE(min_sep, d_des - 0.02);
}

void ServiceE2E::restartKeepsConfirmedTarget(int domain, const Vec3& goal) {
  const std::string d = std::to_string(domain);
  const std::string fleet = kConfig + "/fleet_paper_square.yaml";
  const std::string journal = (dir_ / "manager.journal").string();
  const std::vector<std::string> serve_args = {"serve",     "--config", fleet,        "--domain", d,
                                               "--journal", journal,    "--duration", "60"};
  Peer peer(domain);
  Process& sim = start("sim", {"sim", "--config", fleet, "--domain", d, "--duration", "60"});
  Process& serve1 = start("serve1", serve_args);
  ASSERT_TRUE(peer.waitForStatus([](const auto& st) { return entryFor(st, 0) != nullptr; }, 15))
      << serve1.log();
  char pos[64];
  std::snprintf(pos, sizeof pos, "%.2f,%.2f,%.2f", goal[0], goal[1], goal[2]);
  Process& target = start("target", {"target", "--drone", "0", "--pos", pos, "--domain", d});
  ASSERT_EQ(target.wait(20), 0) << target.log();
  // The crash right after the confirmation.
  serve1.signal(SIGKILL);
  ASSERT_EQ(serve1.wait(5), 128 + SIGKILL);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  peer.waitForStatus([](const auto&) { return false; }, 0.2);  // drops serve1's last statuses

  Process& serve2 = start("serve2", serve_args);
  auto near = [&](const double* v, double tol) {
    return std::hypot(v[0] - goal[0], v[1] - goal[1], v[2] - goal[2]) < tol;
  };
  EXPECT_TRUE(peer.waitForStatus(
      [&](const auto& st) {
        const auto* e = entryFor(st, 0);
        return e && near(e->ref, 1e-9);
      },
      3.0))
      << "the new manager's reference for drone 0 is not the confirmed target within 3 s\n"
      << serve2.log();
  EXPECT_NE(serve2.log().find("resumed 1 targets and 0 scheduled steps"), std::string::npos)
      << serve2.log();
  EXPECT_TRUE(peer.waitForStatus(
      [&](const auto& st) {
        const auto* e = entryFor(st, 0);
        return e && near(e->ref, 1e-9) && near(e->state, 0.1);
      },
      20))
      << "drone 0 did not fly to the resumed target\n"
      << serve2.log();
  EXPECT_EQ(sim.wait(0.1), -1) << "sim died";
  EXPECT_EQ(serve2.stop(), 0) << serve2.log();
}

// Given a target confirmed by `fleetmpc target` (exit 0 after the manager's ack), when the
// manager is killed (SIGKILL) and a new one starts on the same journal, then within 3 s its
// reference for the drone is that target again and the drone flies to it.
TEST_F(ServiceE2E, RestartKeepsConfirmedTarget) {
  restartKeepsConfirmedTarget(80, Vec3(1.0, 0.5, 1.5));
}

// Given no fleet manager but another target reader on the domain (it matches and acknowledges
// the sample on the DDS level), `fleetmpc target` exits 1 within --confirm-timeout + 2 s with
// the timeout message.
TEST_F(ServiceE2E, TargetWithoutManagerTimesOut) {
  const std::string domain = "81";
  Peer peer(81);
  Entity reader = makeTargetEndpoint(peer.topics.participant, peer.topics.target, Role::kReader);
  const auto t0 = std::chrono::steady_clock::now();
  Process& target = start("target", {"target", "--drone", "0", "--pos", "1,1,1", "--domain", domain,
                                     "--confirm-timeout", "2"});
  const int code = target.wait(10);
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(code, 1) << target.log();
  EXPECT_LT(took, 4.0) << target.log();
  EXPECT_NE(target.log().find("no fleet manager confirmed target seq "), std::string::npos)
      << target.log();
  EXPECT_NE(target.log().find(" for drone 0 within 2.0 s"), std::string::npos) << target.log();
  // The sample did reach the other reader: a DDS acknowledgement is not a confirmation.
  void* samples[1] = {nullptr};
  dds_sample_info_t info;
  const int n = dds_take(reader, samples, &info, 1, 1);
  EXPECT_EQ(n, 1);
  if (n > 0) dds_return_loan(reader, samples, n);
}

// Given a drone holding its position under the manager, when a second writer publishes that
// drone's state (x = 50, sequence number 1, at 200 Hz for 2 s: the attack of the security issue),
// then the manager raises duplicate_writer, never flies on the fake state (the drone moves less
// than 5 cm), holds it in hover meanwhile, and tracks again once the intruder is silent.
TEST_F(ServiceE2E, SecondStateWriterIsAlarmedAndNeverFlownOn) {
  const std::string domain = "70";
  const std::string fleet = kConfig + "/fleet_paper_square.yaml";
  Peer peer(70);
  Process& serve =
      start("serve", {"serve", "--config", fleet, "--domain", domain, "--duration", "40"});
  Process& sim = start("sim", {"sim", "--config", fleet, "--domain", domain, "--duration", "40"});
  Vec3 x0 = Vec3::Zero();
  ASSERT_TRUE(peer.waitForStatus(
      [&](const auto& st) {
        const auto* e = entryFor(st, 0);
        if (!e || e->mode != fleetmpc_msg_MODE_TRACKING || st.updates < 10) return false;
        x0 = Vec3(e->state[0], e->state[1], e->state[2]);
        return true;
      },
      15));
  Entity writer = makeStateEndpoint(peer.topics.participant, peer.topics.state, Role::kWriter);
  ASSERT_TRUE(waitForMatch(writer, 1, 10));
  std::atomic<bool> attacking{true};
  std::thread attack([&] {
    fleetmpc_msg_DroneState s{};
    s.drone_id = 0;
    s.seq = 1;
    s.x = 50.0;
    s.y = 1.0;
    s.z = 1.0;
    const int64_t end = monotonicNs() + 2'000'000'000LL;
    while (monotonicNs() < end) {
      s.stamp_ns = wallNs();
      dds_write(writer, &s);
      dds_sleepfor(DDS_MSECS(5));
    }
    attacking = false;
  });
  bool alarm = false, held = false;
  double moved = 0.0;
  peer.waitForStatus(
      [&](const auto& st) {
        alarm = alarm || hasEvent(st, "duplicate_writer", 0);
        if (const auto* e = entryFor(st, 0)) {
          held = held || e->mode == fleetmpc_msg_MODE_HOLD_DUPLICATE;
          moved = std::max(moved, (Vec3(e->state[0], e->state[1], e->state[2]) - x0).norm());
        }
        return !attacking;
      },
      10);
  attack.join();
  EXPECT_TRUE(alarm) << serve.log();
  EXPECT_TRUE(held);
  EXPECT_LT(moved, 0.05) << "the drone was flown on the fake state";
  bool resolved = false;
  EXPECT_TRUE(peer.waitForStatus(
      [&](const auto& st) {
        resolved = resolved || hasEvent(st, "duplicate_resolved", 0);
        const auto* e = entryFor(st, 0);
        return resolved && e && e->mode == fleetmpc_msg_MODE_TRACKING;
      },
      5))
      << serve.log();
  EXPECT_EQ(sim.wait(0.1), -1) << "sim died";
  EXPECT_EQ(serve.stop(), 0) << serve.log();
}

// Given a drone that joined, when its state is replayed with a source timestamp 3 s old, then
// the sample is rejected with its age and the drone's state is not the replayed one.
TEST_F(ServiceE2E, ReplayedOldStateIsNotUsed) {
  const std::string domain = "71";
  Process& serve = start("serve", {"serve", "--config", kConfig + "/fleet_paper_square.yaml",
                                   "--domain", domain, "--duration", "40"});
  Peer peer(71);
  Entity writer = makeStateEndpoint(peer.topics.participant, peer.topics.state, Role::kWriter);
  ASSERT_TRUE(waitForMatch(writer, 1, 15));
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  auto write = [&](uint64_t seq, double x, int64_t stamp) {
    fleetmpc_msg_DroneState s{};
    s.drone_id = 0;
    s.seq = seq;
    s.stamp_ns = stamp;
    s.x = x;
    s.y = 1;
    s.z = 1;
    ASSERT_GE(dds_write(writer, &s), 0);
  };
  write(10, -1.0, wallNs());
  ASSERT_TRUE(peer.waitForStatus([](const auto& st) { return entryFor(st, 0) != nullptr; }, 10));
  write(11, 3.0, wallNs() - 3'000'000'000LL);
  bool rejected = false, replayed = false;
  peer.waitForStatus(
      [&](const auto& st) {
        for (uint32_t i = 0; i < st.events._length; ++i) {
          const auto& e = st.events._buffer[i];
          rejected = rejected || (std::string(e.code) == "state_rejected" && e.drone_id == 0 &&
                                  std::string(e.text).find("3.0") != std::string::npos);
        }
        const auto* e = entryFor(st, 0);
        replayed = replayed || (e && e->state[0] == 3.0);
        return rejected;
      },
      5);
  EXPECT_TRUE(rejected) << serve.log();
  EXPECT_FALSE(replayed);
  EXPECT_EQ(serve.stop(), 0) << serve.log();
}

// Given a drone under the manager, when a rogue writer sends it full-forward commands at 50 Hz
// for 2 s, then the simulator ignores them (the drone moves less than 5 cm) and reports them.
TEST_F(ServiceE2E, RogueCommandsAreIgnoredByTheSimulator) {
  const std::string domain = "72";
  const std::string fleet = kConfig + "/fleet_paper_square.yaml";
  Peer peer(72);
  Process& serve =
      start("serve", {"serve", "--config", fleet, "--domain", domain, "--duration", "40"});
  Process& sim = start("sim", {"sim", "--config", fleet, "--domain", domain, "--duration", "40"});
  Vec3 x0 = Vec3::Zero();
  ASSERT_TRUE(peer.waitForStatus(
      [&](const auto& st) {
        const auto* e = entryFor(st, 0);
        if (!e || st.updates < 10) return false;
        x0 = Vec3(e->state[0], e->state[1], e->state[2]);
        return true;
      },
      15));
  Entity writer = makeCommandEndpoint(peer.topics.participant, peer.topics.command, Role::kWriter);
  ASSERT_TRUE(waitForMatch(writer, 1, 10));
  fleetmpc_msg_VelocityCommand c{};
  c.drone_id = 0;
  c.u_f = 1.0;
  c.mode = fleetmpc_msg_MODE_TRACKING;
  for (int k = 0; k < 100; ++k) {
    c.seq = static_cast<uint64_t>(k + 1);
    c.stamp_ns = wallNs();
    dds_write(writer, &c);
    dds_sleepfor(DDS_MSECS(20));
  }
  double moved = 0.0;
  peer.waitForStatus(
      [&](const auto& st) {
        if (const auto* e = entryFor(st, 0))
          moved = std::max(moved, (Vec3(e->state[0], e->state[1], e->state[2]) - x0).norm());
        return false;
      },
      1.0);
  EXPECT_LT(moved, 0.05) << "the simulator obeyed a rogue writer";
  EXPECT_EQ(sim.stop(), 0);
  EXPECT_NE(sim.log().find("rogue_command"), std::string::npos) << sim.log();
  EXPECT_EQ(serve.stop(), 0) << serve.log();
}

// Given a manager and one simulator of 50 drones (config/arena_circle50.yaml served as a fleet),
// when they all start at once, then every drone is in the plan, tracking, within 1 s of the first
// join (the tester's figure: 87 ms), and the manager keeps running.
TEST_F(ServiceE2E, RealtimeFiftyDronesJoinAtOnce) {
  const std::string domain = "73";
  const std::string fleet = kConfig + "/arena_circle50.yaml";
  Peer peer(73);
  Process& serve =
      start("serve", {"serve", "--config", fleet, "--domain", domain, "--duration", "40"});
  std::this_thread::sleep_for(std::chrono::seconds(1));
  Process& sim = start("sim", {"sim", "--config", fleet, "--domain", domain, "--duration", "40"});
  int64_t first = 0, all = 0;
  const bool joined = peer.waitForStatus(
      [&](const auto& st) {
        int tracking = 0;
        for (uint32_t i = 0; i < st.drones._length; ++i)
          tracking += st.drones._buffer[i].mode == fleetmpc_msg_MODE_TRACKING;
        if (st.drones._length > 0 && first == 0) first = st.stamp_ns;
        if (tracking == 50) all = st.stamp_ns;
        return tracking == 50;
      },
      30);
  ASSERT_TRUE(joined) << serve.log();
  const double join_s = (all - first) * 1e-9;
  std::printf("50 drones: all tracking %.3f s after the first join\n", join_s);
  EXPECT_LT(join_s, 1.0);
  EXPECT_EQ(sim.wait(0.1), -1) << "sim died";
  EXPECT_EQ(serve.stop(), 0) << serve.log();
}
