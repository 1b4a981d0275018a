// Maps over DDS (issue 18): `serve` refuses targets in walls, in the keep-out and in closed rooms
// with the nearest free point (the previous target kept), flies a detour along its global path,
// and brakes a drone whose plan is forced into a wall. Real `fleetmpc` processes on loopback,
// DDS domains 190-197.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <string>
#include <thread>
#include <vector>

#include "dds_support.hpp"
#include "e2e_support.hpp"
#include "fleet_manager.hpp"
#include "fleet_test_access.hpp"
#include "map_scenario.hpp"
#include "service_config.hpp"

namespace fs = std::filesystem;
using namespace fleetmpc;
using namespace fleetmpc::service;
using namespace fleetmpc::e2e;

namespace {

class MapService : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           ("fleetmpc_map_e2e_" + std::string(info->name()) + "_" + std::to_string(getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    setenv("XDG_STATE_HOME", dir_.c_str(), 1);
  }
  void TearDown() override {
    procs_.clear();
    if (!HasFailure()) fs::remove_all(dir_);
  }
  Process& start(const std::string& name, std::vector<std::string> args) {
    args.insert(args.begin(), kCli);
    procs_.push_back(std::make_unique<Process>(args, (dir_ / (name + ".log")).string()));
    return *procs_.back();
  }
  /// The hall of test_map_scenarios.cpp (a wall across it at x = 5 up to y = 4, a closed room in
  /// the corner beyond it, keep-out 0.5 m) with one drone, as a fleet configuration.
  std::string hallFleet(const std::string& start) {
    const fs::path spec = dir_ / "hall_spec.yaml";
    std::ofstream(spec) << "resolution: 0.1\nbounds: {min: [0, 0, 0], max: [10, 6, 3]}\nshapes:\n"
                           "  - {type: wall, from: [5, 0], to: [5, 4], thickness: 0.2}\n"
                           "  - {type: wall, from: [8, 4], to: [10, 4], thickness: 0.2}\n"
                           "  - {type: wall, from: [8, 4], to: [8, 6], thickness: 0.2}\n";
    const fs::path p = dir_ / "hall_fleet.yaml";
    std::ofstream(p) << "name: hall_fleet\nduration: 60\n"
                        "solver: {horizon: 1.0, stages: 10, fd_step: 0.001, kmax: 10, zeta: 10.0, "
                        "sampling_period: 0.1}\npair_avoidance: {approach_distance: 1.5}\n"
                        "map: {spec: hall_spec.yaml, unknown: occupied, max_distance: 3.0, "
                        "sigmoid: {a: 20, b: 30, d: 0.5}}\n"
                        "drones:\n  - {id: 1, initial_state: ["
                     << start << ", 0, 0, 0], targets: [{t: 0, state: [" << start
                     << ", 0, 0, 0]}]}\n"
                        "service: {state_rate: 100.0, stale_after: 0.3, state_timeout: 1.0, "
                        "watchdog: 0.25}\n";
    return p.string();
  }
  fs::path dir_;
  std::vector<std::unique_ptr<Process>> procs_;
};

bool rejectedWith(const fleetmpc_msg_FleetStatus& st, const std::string& needle) {
  for (uint32_t i = 0; i < st.events._length; ++i) {
    const auto& e = st.events._buffer[i];
    if (std::string(e.code) == "target_rejected" && e.drone_id == 1 &&
        std::string(e.text).find(needle) != std::string::npos)
      return true;
  }
  return false;
}

}  // namespace

// Given one drone in the hall served over DDS, when targets inside the wall, inside its keep-out
// and in the closed room are sent, then each is refused (the client exits 1 naming the fault and
// the nearest free point; a target_rejected event with the point) and the reference stays where
// the drone joined; when a target behind the wall is sent, the drone flies round the wall's end
// on its path and arrives, never nearer the map than the keep-out minus 2 cm.
TEST_F(MapService, TargetChecksAndADetourOverDds) {
  const std::string fleet = hallFleet("3.5, 1.5, 1.5");
  const std::string domain = "190";
  Process& serve =
      start("serve", {"serve", "--config", fleet, "--domain", domain, "--duration", "60"});
  Process& sim = start("sim", {"sim", "--config", fleet, "--domain", domain, "--duration", "60"});
  Peer peer(190);
  ASSERT_TRUE(peer.waitForStatus([&](const auto& st) { return entryFor(st, 1) != nullptr; }, 15))
      << serve.log();
  struct Refusal {
    std::string pos, client, event;
  };
  const std::vector<Refusal> refusals = {
      {"5,2,1.5,0", "rejected: map: occupied; nearest free (", "(5.00, 2.00, 1.50) occupied"},
      {"4.6,2,1.5,0", "rejected: map: in the keep-out; nearest free (",
       "(4.60, 2.00, 1.50) in the keep-out"},
      {"9,5,1.5,0", "rejected: map: not connected; nearest free (",
       "(9.00, 5.00, 1.50) not connected"}};
  for (std::size_t k = 0; k < refusals.size(); ++k) {
    Process& t = start("target" + std::to_string(k),
                       {"target", "--drone", "1", "--pos", refusals[k].pos, "--domain", domain});
    EXPECT_EQ(t.wait(20), 1) << t.log();
    EXPECT_NE(t.log().find(refusals[k].client), std::string::npos) << t.log();
    EXPECT_TRUE(
        peer.waitForStatus([&](const auto& st) { return rejectedWith(st, refusals[k].event); }, 5))
        << refusals[k].event;
  }
  // The reference is still where the drone joined.
  ASSERT_TRUE(peer.waitForStatus(
      [&](const auto& st) {
        const auto* e = entryFor(st, 1);
        return e && (Vec3(e->ref[0], e->ref[1], e->ref[2]) - Vec3(3.5, 1.5, 1.5)).norm() < 0.05;
      },
      5));
  Process& go =
      start("target_go", {"target", "--drone", "1", "--pos", "6.5,1.5,1.5,0", "--domain", domain});
  EXPECT_EQ(go.wait(20), 0) << go.log();
  const ScenarioMap map = *loadScenarioMap(fleet);
  double min_dist = std::numeric_limits<double>::infinity(), max_y = 0.0;
  bool arrived = false;
  const int64_t end = monotonicNs() + 40'000'000'000LL;
  while (!arrived && monotonicNs() < end) {
    peer.waitForStatus(
        [&](const auto& st) {
          const auto* e = entryFor(st, 1);
          if (!e) return false;
          const Vec3 p(e->state[0], e->state[1], e->state[2]);
          min_dist = std::min(min_dist, map.field->distance(p));
          max_y = std::max(max_y, p.y());
          arrived = (p - Vec3(6.5, 1.5, 1.5)).norm() < 0.1;
          return true;
        },
        0.5);
  }
  EXPECT_TRUE(arrived) << serve.log();
  EXPECT_GE(min_dist, 0.5 - 0.02);
  EXPECT_GT(max_y, 4.0);  // round the wall's end
  EXPECT_EQ(sim.wait(0.1), -1) << "sim died";
  EXPECT_EQ(serve.stop(), 0) << serve.log();
  // The paths were planned on the worker (the join's hold, the detour), reported at the end.
  EXPECT_NE(serve.log().find("paths planned"), std::string::npos) << serve.log();
  std::printf("%s", serve.log().substr(serve.log().rfind("serve: ")).c_str());
}

// Given one drone 0.8 m in front of the wall (facing it) and the manager in this process, when
// from update 30 every solve starts from a warm start poisoned to fly at twice the forward bound
// into the wall, then the manager brakes the drone (mode brake, a plan_unsafe event naming the
// stage and the distance) and the drone, flown by `fleetmpc sim`, keeps the keep-out minus 2 cm.
TEST_F(MapService, PoisonedWarmStartBrakesOverDds) {
  const std::string fleet = hallFleet("4.1, 2, 1.5");
  Process& sim = start("sim", {"sim", "--config", fleet, "--domain", "191", "--duration", "30"});
  FleetConfig c = loadFleetConfig(fleet);
  c.service.domain_id = 191;
  Peer peer(191);
  std::atomic<bool> saw_event{false}, saw_brake{false};
  double min_dist = std::numeric_limits<double>::infinity();
  std::atomic<bool> done{false};
  std::thread watch([&] {
    while (!done) {
      peer.waitForStatus(
          [&](const auto& st) {
            const auto* e = entryFor(st, 1);
            if (e && e->mode == fleetmpc_msg_MODE_BRAKE) saw_brake = true;
            for (uint32_t i = 0; i < st.events._length; ++i) {
              const auto& ev = st.events._buffer[i];
              if (std::string(ev.code) == "plan_unsafe" && ev.drone_id == 1 &&
                  std::string(ev.text).find("from the map: brake") != std::string::npos)
                saw_event = true;
            }
            if (e) {
              min_dist = std::min(
                  min_dist, c.map->field->distance(Vec3(e->state[0], e->state[1], e->state[2])));
            }
            return true;
          },
          0.2);
    }
  });
  ManagerOptions o;
  o.duration_s = 12.0;
  o.quiet = true;
  o.before_update = [](uint64_t n, FleetController& fc) {
    if (n < 30 || fc.droneCount() == 0) return;
    Vec& u = FleetControllerTestAccess::plannedInputs(fc);
    const int nu = fc.problem().nu();
    for (int i = 0; i < fc.solver().stages(); ++i) u[i * nu] = 2.0;
  };
  const ManagerReport r = runFleetManager(c, o);
  done = true;
  watch.join();
  EXPECT_GT(r.plan_unsafe_commands, 20u);
  EXPECT_TRUE(saw_event.load());
  EXPECT_TRUE(saw_brake.load());
  EXPECT_GE(min_dist, 0.5 - 0.02);
  EXPECT_EQ(sim.wait(0.1), -1) << "sim died";
}

namespace {

/// The window hall of MapFleet.ParkedDroneOnThePathIsPlannedRound as a fleet configuration: a
/// cross wall at x = 5 m with a 2 m square window (y 1.5 .. 3.5, z 0.5 .. 2.5) on the straight
/// line and a full-height gap at its end (y 4.2 .. 6); pair keep-out 1 m, map keep-out 0.5 m.
/// Drone 1 starts at (2, 2.5, 1.5), drone 2 in the middle of the window.
std::string windowFleet(const fs::path& dir) {
  std::ofstream(dir / "window_spec.yaml")
      << "resolution: 0.1\nbounds: {min: [0, 0, 0], max: [10, 6, 3]}\nshapes:\n"
         "  - {type: wall, from: [5, 0], to: [5, 1.5], thickness: 0.2}\n"
         "  - {type: box, min: [4.9, 1.5, 0], max: [5.1, 3.5, 0.5]}\n"
         "  - {type: box, min: [4.9, 1.5, 2.5], max: [5.1, 3.5, 3]}\n"
         "  - {type: wall, from: [5, 3.5], to: [5, 4.2], thickness: 0.2}\n";
  const fs::path p = dir / "window_fleet.yaml";
  std::ofstream(p) << "name: window_fleet\nduration: 60\n"
                      "solver: {horizon: 1.0, stages: 10, fd_step: 0.001, kmax: 10, zeta: 10.0, "
                      "sampling_period: 0.1}\n"
                      "pair_avoidance: {a: 3, b: 30, d: 1, lateral_bias: 2, approach_distance: "
                      "1.5}\n"
                      "map: {spec: window_spec.yaml, unknown: occupied, max_distance: 3.0, "
                      "sigmoid: {a: 20, b: 30, d: 0.5}}\n"
                      "drones:\n"
                      "  - {id: 1, initial_state: [2, 2.5, 1.5, 0, 0, 0], targets: [{t: 0, state: "
                      "[2, 2.5, 1.5, 0, 0, 0]}]}\n"
                      "  - {id: 2, initial_state: [5, 2.5, 1.5, 0, 0, 0], targets: [{t: 0, state: "
                      "[5, 2.5, 1.5, 0, 0, 0]}]}\n"
                      "service: {state_rate: 100.0, stale_after: 0.3, state_timeout: 1.0, "
                      "watchdog: 0.25}\n";
  return p.string();
}

/// Publishes drone `id`'s state at `p` (at rest) at 100 Hz until stopped or `for_s` has passed:
/// a drone that flies none of its commands (it hovers where it is), or, cut short, one that
/// falls silent there.
class FixedStatePublisher {
 public:
  FixedStatePublisher(Peer& peer, uint32_t id, const Vec3& p, double for_s)
      : writer_(makeStateEndpoint(peer.topics.participant, peer.topics.state, Role::kWriter)),
        thread_([this, id, p, for_s] {
          const int64_t end = monotonicNs() + static_cast<int64_t>(for_s * 1e9);
          uint64_t seq = 0;
          while (!stop_ && monotonicNs() < end) {
            fleetmpc_msg_DroneState s{};
            s.drone_id = id;
            s.seq = ++seq;
            s.stamp_ns = wallNs();
            s.x = p.x();
            s.y = p.y();
            s.z = p.z();
            dds_write(writer_, &s);
            dds_sleepfor(DDS_MSECS(10));
          }
        }) {}
  ~FixedStatePublisher() {
    stop_ = true;
    thread_.join();
  }

 private:
  Entity writer_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

struct WindowFlight {
  ManagerReport report;
  bool arrived = false;
  double min_map = std::numeric_limits<double>::infinity();
  double min_pair = std::numeric_limits<double>::infinity();
  double max_y = 0.0;
  int replanned_events = 0;
  int target_code = -1;
  std::string target_log;
};

/// Drone 1 (flown by `fleetmpc sim`) is sent through the window while drone 2 holds in it (its
/// states from this process, live for `drone2_live_s`, then silent); the manager runs in this
/// process in real time (deadline misses counted as `serve` counts them).
WindowFlight flyThroughTheWindow(const fs::path& dir, int domain, double drone2_live_s,
                                 std::vector<std::unique_ptr<Process>>* procs) {
  const std::string fleet = windowFleet(dir);
  FleetConfig c = loadFleetConfig(fleet);
  c.service.domain_id = domain;
  const std::string dom = std::to_string(domain);
  procs->push_back(
      std::make_unique<Process>(std::vector<std::string>{kCli, "sim", "--config", fleet, "--domain",
                                                         dom, "--duration", "60", "--drones", "1"},
                                (dir / "sim.log").string()));
  Peer peer(domain);
  FixedStatePublisher drone2(peer, 2, Vec3(5, 2.5, 1.5), drone2_live_s);
  WindowFlight f;
  std::atomic<bool> done{false};
  std::thread watch([&] {
    // Both drones joined: drone 1 is sent beyond the window.
    peer.waitForStatus(
        [&](const auto& st) { return entryFor(st, 1) != nullptr && entryFor(st, 2) != nullptr; },
        15);
    if (drone2_live_s < 5.0) dds_sleepfor(DDS_SECS(3));  // drone 2 silent (lost) by now
    Process target({kCli, "target", "--drone", "1", "--pos", "8,2.5,1.5,0", "--domain", dom},
                   (dir / "target.log").string());
    f.target_code = target.wait(20);
    f.target_log = target.log();
    while (!done) {
      peer.waitForStatus(
          [&](const auto& st) {
            for (uint32_t i = 0; i < st.events._length; ++i) {
              const auto& ev = st.events._buffer[i];
              if (std::string(ev.code) == "path_replanned" && ev.drone_id == 1)
                ++f.replanned_events;
            }
            const auto* e = entryFor(st, 1);
            if (!e) return false;
            const Vec3 p(e->state[0], e->state[1], e->state[2]);
            f.min_map = std::min(f.min_map, c.map->field->distance(p));
            f.min_pair = std::min(f.min_pair, (p - Vec3(5, 2.5, 1.5)).norm());
            f.max_y = std::max(f.max_y, p.y());
            f.arrived = f.arrived || (p - Vec3(8, 2.5, 1.5)).norm() < 0.1;
            return true;
          },
          0.2);
    }
  });
  ManagerOptions o;
  o.duration_s = 45.0;
  o.quiet = true;
  f.report = runFleetManager(c, o);
  done = true;
  watch.join();
  return f;
}

void expectPlannedRoundTheWindow(const WindowFlight& f) {
  EXPECT_EQ(f.target_code, 0) << f.target_log;
  EXPECT_TRUE(f.arrived);
  EXPECT_GT(f.max_y, 4.0);  // through the gap at the wall's end, not the window
  EXPECT_GE(f.min_map, 0.5 - 0.02);
  EXPECT_GE(f.min_pair, 1.0 - 0.02);
  // Counted and bounded: at most 4 tries per target, one every 3 s.
  EXPECT_GE(f.report.drone_replans, 1u);
  EXPECT_LE(f.report.drone_replans, 4u);
  EXPECT_GE(f.replanned_events, 1);
  // The re-plans run on the worker: no control update missed its deadline meanwhile.
  EXPECT_EQ(f.report.deadline_misses, 0u);
  std::printf(
      "updates %llu, deadline misses %llu, longest update %.1f ms, latest start %.1f ms, "
      "tries round parked drones %llu, longest planning %.1f ms, min map %.3f m, min pair "
      "%.3f m\n",
      static_cast<unsigned long long>(f.report.updates),
      static_cast<unsigned long long>(f.report.deadline_misses), f.report.max_update_ms,
      f.report.max_start_late_ms, static_cast<unsigned long long>(f.report.drone_replans),
      f.report.max_plan_s * 1e3, f.min_map, f.min_pair);
}

}  // namespace

// Re-planning round a parked drone in `serve` (issue 18, item 3): drone 2 holds in the window and
// flies none of its commands (its states stay where it is); drone 1, sent through the window,
// stalls in front of it, is planned again round it on the path worker (StallReplan, as `run`),
// through the gap at the wall's end, and arrives; pair and map keep-outs held (2 cm), the
// re-plans counted and bounded, and no control update misses its deadline.
TEST_F(MapService, ParkedDroneOnThePathIsPlannedRoundOverDds) {
  expectPlannedRoundTheWindow(flyThroughTheWindow(dir_, 192, 1e9, &procs_));
}

// The same with drone 2 silent (its states stop after 3 s: stale, then lost): an obstacle at its
// braking envelope, planned round as a parked drone.
TEST_F(MapService, SilentDroneOnThePathIsPlannedRoundOverDds) {
  expectPlannedRoundTheWindow(flyThroughTheWindow(dir_, 193, 3.0, &procs_));
}

// The pair part of serve's plan check (issue 18, item 4, as MapChecks does in `run`): in the
// hall, drone 1 holds 1.6 m ahead (+x) of drone 7, both flown by `fleetmpc sim`; from update 30
// every solve starts from a warm start poisoned to fly drone 7 forward at twice the bound, into
// drone 1. Both brake (mode brake, a plan_unsafe event naming the other drone) and the pair keeps
// its keep-out minus 2 cm.
TEST_F(MapService, PoisonedPlanIntoAnotherDroneBrakesBothOverDds) {
  const fs::path p = dir_ / "pair_fleet.yaml";
  {
    std::string text;
    std::ifstream in(hallFleet("2, 4.5, 1.5"));
    text.assign(std::istreambuf_iterator<char>(in), {});
    const std::string one = "drones:\n  - {id: 1,";
    const auto at = text.find(one);
    ASSERT_NE(at, std::string::npos);
    text.replace(at, one.size(),
                 "drones:\n  - {id: 1, initial_state: [3.6, 4.5, 1.5, 0, 0, 0], targets: [{t: 0, "
                 "state: [3.6, 4.5, 1.5, 0, 0, 0]}]}\n  - {id: 7,");
    std::ofstream(p) << text;
  }
  Process& sim =
      start("sim", {"sim", "--config", p.string(), "--domain", "194", "--duration", "30"});
  FleetConfig c = loadFleetConfig(p.string());
  ASSERT_EQ(c.scenario.drones.size(), 2u);
  c.service.domain_id = 194;
  const double keep_out = c.scenario.pair_avoidance.sigmoid.d;
  Peer peer(194);
  std::atomic<bool> done{false};
  bool event_1 = false, event_7 = false, brake_1 = false, brake_7 = false;
  double min_pair = std::numeric_limits<double>::infinity();
  std::string texts;
  std::thread watch([&] {
    while (!done) {
      peer.waitForStatus(
          [&](const auto& st) {
            for (uint32_t i = 0; i < st.events._length; ++i) {
              const auto& ev = st.events._buffer[i];
              const std::string text = ev.text;
              if (std::string(ev.code) != "plan_unsafe") continue;
              texts += text + "\n";
              if (ev.drone_id == 1 && text.find("from drone 7's plan") != std::string::npos)
                event_1 = true;
              if (ev.drone_id == 7 && text.find("from drone 1's plan") != std::string::npos)
                event_7 = true;
            }
            const auto* a = entryFor(st, 1);
            const auto* b = entryFor(st, 7);
            if (a && a->mode == fleetmpc_msg_MODE_BRAKE) brake_1 = true;
            if (b && b->mode == fleetmpc_msg_MODE_BRAKE) brake_7 = true;
            if (a && b) {
              min_pair = std::min(min_pair, (Vec3(a->state[0], a->state[1], a->state[2]) -
                                             Vec3(b->state[0], b->state[1], b->state[2]))
                                                .norm());
            }
            return true;
          },
          0.2);
    }
  });
  ManagerOptions o;
  o.duration_s = 12.0;
  o.quiet = true;
  o.before_update = [](uint64_t n, FleetController& fc) {
    const int i7 = fc.indexOf(7);
    if (n < 30 || i7 < 0 || fc.droneCount() < 2) return;
    Vec& u = FleetControllerTestAccess::plannedInputs(fc);
    const int nu = fc.problem().nu();  // all drones' inputs per stage, 4 each, in index order
    for (int k = 0; k < fc.solver().stages(); ++k) u[k * nu + 4 * i7] = 2.0;
  };
  const ManagerReport r = runFleetManager(c, o);
  done = true;
  watch.join();
  EXPECT_GE(r.plan_unsafe_commands, 2u);
  EXPECT_TRUE(event_1) << texts;
  EXPECT_TRUE(event_7) << texts;
  EXPECT_TRUE(brake_1);
  EXPECT_TRUE(brake_7);
  EXPECT_GE(min_pair, keep_out - 0.02);
  EXPECT_EQ(sim.wait(0.1), -1) << "sim died";
  std::printf("plan-unsafe commands %llu, braking commands %llu, min pair %.3f m (keep-out %.2f)\n",
              static_cast<unsigned long long>(r.plan_unsafe_commands),
              static_cast<unsigned long long>(r.brake_commands), min_pair, keep_out);
}

// The right of way in `serve` (as MapFleet.SingleFileDoorTheLargerIdGivesWay in `run`): a wall
// whose only opening is a 1.6 m square window, map keep-out 0.5 m, pair keep-out 1 m: one drone
// at a time. Drones 1 and 2 (`fleetmpc sim`) are sent through it from either side; they stall
// head-on, drone 2 waits off drone 1's path (the wait point searched on the path worker) and
// follows once drone 1 is by. Both arrive, keep-outs held (2 cm), no deadline miss.
TEST_F(MapService, SingleFileDoorTheLargerIdGivesWayOverDds) {
  std::ofstream(dir_ / "door_spec.yaml")
      << "resolution: 0.1\nbounds: {min: [0, 0, 0], max: [10, 6, 3]}\nshapes:\n"
         "  - {type: wall, from: [5, 0], to: [5, 2.2], thickness: 0.2}\n"
         "  - {type: wall, from: [5, 3.8], to: [5, 6], thickness: 0.2}\n"
         "  - {type: box, min: [4.9, 2.2, 0], max: [5.1, 3.8, 0.7]}\n"
         "  - {type: box, min: [4.9, 2.2, 2.3], max: [5.1, 3.8, 3]}\n";
  const fs::path fleet = dir_ / "door_fleet.yaml";
  std::ofstream(fleet) << "name: door_fleet\nduration: 60\n"
                          "solver: {horizon: 1.0, stages: 10, fd_step: 0.001, kmax: 10, zeta: "
                          "10.0, sampling_period: 0.1}\n"
                          "pair_avoidance: {a: 3, b: 30, d: 1, lateral_bias: 2, "
                          "approach_distance: 1.5}\n"
                          "map: {spec: door_spec.yaml, unknown: occupied, max_distance: 3.0, "
                          "sigmoid: {a: 20, b: 30, d: 0.5}, planner: {margin: 0.05}}\n"
                          "drones:\n"
                          "  - {id: 1, initial_state: [2, 3, 1.5, 0, 0, 0], targets: [{t: 0, "
                          "state: [2, 3, 1.5, 0, 0, 0]}]}\n"
                          "  - {id: 2, initial_state: [8, 3.2, 1.5, 0, 0, 0], targets: [{t: 0, "
                          "state: [8, 3.2, 1.5, 0, 0, 0]}]}\n"
                          "service: {state_rate: 100.0, stale_after: 0.3, state_timeout: 1.0, "
                          "watchdog: 0.25}\n";
  Process& sim =
      start("sim", {"sim", "--config", fleet.string(), "--domain", "195", "--duration", "60"});
  FleetConfig c = loadFleetConfig(fleet.string());
  c.service.domain_id = 195;
  Peer peer(195);
  std::atomic<bool> done{false};
  bool arrived_1 = false, arrived_2 = false, yield_event = false;
  double min_pair = std::numeric_limits<double>::infinity();
  double min_map = std::numeric_limits<double>::infinity();
  int codes[2] = {-1, -1};
  std::thread watch([&] {
    peer.waitForStatus(
        [&](const auto& st) { return entryFor(st, 1) != nullptr && entryFor(st, 2) != nullptr; },
        15);
    Process t1({kCli, "target", "--drone", "1", "--pos", "8,3,1.5,0", "--domain", "195"},
               (dir_ / "target1.log").string());
    Process t2({kCli, "target", "--drone", "2", "--pos", "2,3.2,1.5,0", "--domain", "195"},
               (dir_ / "target2.log").string());
    codes[0] = t1.wait(20);
    codes[1] = t2.wait(20);
    while (!done) {
      peer.waitForStatus(
          [&](const auto& st) {
            for (uint32_t i = 0; i < st.events._length; ++i) {
              const auto& ev = st.events._buffer[i];
              if (std::string(ev.code) == "path_yield" && ev.drone_id == 2 &&
                  std::string(ev.text).find("gives way: waits at") != std::string::npos)
                yield_event = true;
            }
            const auto* a = entryFor(st, 1);
            const auto* b = entryFor(st, 2);
            if (!a || !b) return false;
            const Vec3 pa(a->state[0], a->state[1], a->state[2]);
            const Vec3 pb(b->state[0], b->state[1], b->state[2]);
            min_pair = std::min(min_pair, (pa - pb).norm());
            min_map = std::min({min_map, c.map->field->distance(pa), c.map->field->distance(pb)});
            arrived_1 = arrived_1 || (pa - Vec3(8, 3, 1.5)).norm() < 0.1;
            arrived_2 = arrived_2 || (pb - Vec3(2, 3.2, 1.5)).norm() < 0.1;
            return true;
          },
          0.2);
    }
  });
  ManagerOptions o;
  o.duration_s = 50.0;
  o.quiet = true;
  const ManagerReport r = runFleetManager(c, o);
  done = true;
  watch.join();
  EXPECT_EQ(codes[0], 0);
  EXPECT_EQ(codes[1], 0);
  EXPECT_TRUE(arrived_1);
  EXPECT_TRUE(arrived_2);
  EXPECT_TRUE(yield_event);
  EXPECT_GE(r.yields, 1u);
  EXPECT_LE(r.yields, 4u);
  EXPECT_GE(min_pair, 1.0 - 0.02);
  EXPECT_GE(min_map, 0.5 - 0.02);
  EXPECT_EQ(r.deadline_misses, 0u);
  EXPECT_EQ(sim.wait(0.1), -1) << "sim died";
  std::printf(
      "yields %llu, tries round parked drones %llu, updates %llu, deadline misses %llu, "
      "longest update %.1f ms, longest planning %.1f ms, min pair %.3f m, min map %.3f m\n",
      static_cast<unsigned long long>(r.yields), static_cast<unsigned long long>(r.drone_replans),
      static_cast<unsigned long long>(r.updates),
      static_cast<unsigned long long>(r.deadline_misses), r.max_update_ms, r.max_plan_s * 1e3,
      min_pair, min_map);
}
