// Service layer without processes: configuration, missions, sample checks, membership.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>

#include "clients.hpp"
#include "commands.hpp"
#include "dynamic_fleet.hpp"
#include "fleetmpc/mapping/map_avoidance_cost.hpp"
#include "journal.hpp"
#include "log_limiter.hpp"
#include "sample_validation.hpp"
#include "service_config.hpp"

using namespace fleetmpc;
using namespace fleetmpc::service;

namespace {

std::string scenarioWith(const std::string& service_yaml) {
  std::ifstream in(FLEETMPC_CONFIG_DIR "/paper_square.yaml");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str() + service_yaml;
}

std::string configError(const std::string& yaml) {
  try {
    parseFleetConfig(yaml, "fleet.yaml");
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

fleetmpc_msg_DroneState goodState() {
  fleetmpc_msg_DroneState s{};
  s.drone_id = 0;
  s.seq = 1;
  s.x = 1.0;
  s.z = 1.0;
  return s;
}

}  // namespace

TEST(ServiceConfig, ReadsEveryKey) {
  const FleetConfig c = parseFleetConfig(scenarioWith(R"(service:
  domain_id: 17
  topic_prefix: lab/
  manager_id: 3
  control_period: 0.05
  state_rate: 50
  stale_after: 0.2
  state_timeout: 2.0
  watchdog: 0.4
  liveliness_lease: 0.3
  sim_latency: 0.02
  limits: {max_abs_position: 10, max_speed: 3}
  ros2: {cmd_vel: true, pose_input: true, prefix: cf}
)"),
                                         "fleet.yaml");
  EXPECT_EQ(c.service.domain_id, 17);
  EXPECT_EQ(c.service.topic_prefix, "lab/");
  EXPECT_EQ(c.service.manager_id, 3);
  EXPECT_DOUBLE_EQ(c.controlPeriod(), 0.05);
  EXPECT_DOUBLE_EQ(c.service.state_rate, 50.0);
  EXPECT_DOUBLE_EQ(c.service.stale_after, 0.2);
  EXPECT_DOUBLE_EQ(c.service.state_timeout, 2.0);
  EXPECT_DOUBLE_EQ(c.service.watchdog, 0.4);
  EXPECT_DOUBLE_EQ(c.service.liveliness_lease, 0.3);
  EXPECT_DOUBLE_EQ(c.service.sim_latency, 0.02);
  EXPECT_DOUBLE_EQ(c.service.limits.max_abs_position, 10.0);
  EXPECT_DOUBLE_EQ(c.service.limits.max_speed, 3.0);
  EXPECT_TRUE(c.service.ros2.cmd_vel);
  EXPECT_TRUE(c.service.ros2.pose_input);
  EXPECT_EQ(c.service.ros2.prefix, "cf");
}

TEST(ServiceConfig, DefaultsWithoutServiceSection) {
  const FleetConfig c = parseFleetConfig(scenarioWith(""), "fleet.yaml");
  EXPECT_EQ(c.service.domain_id, 0);
  EXPECT_DOUBLE_EQ(c.service.state_rate, 100.0);
  EXPECT_DOUBLE_EQ(c.controlPeriod(), 0.1);
}

TEST(ServiceConfig, CommittedFleetConfigsLoad) {
  EXPECT_NO_THROW(loadFleetConfig(FLEETMPC_CONFIG_DIR "/fleet_paper_square.yaml"));
  EXPECT_NO_THROW(loadFleetConfig(FLEETMPC_CONFIG_DIR "/fleet_swap4.yaml"));
  EXPECT_NO_THROW(loadFleetConfig(FLEETMPC_CONFIG_DIR "/fleet_circle10.yaml"));
  EXPECT_NO_THROW(loadFleetConfig(FLEETMPC_CONFIG_DIR "/fleet_circle20.yaml"));
  EXPECT_EQ(loadMission(FLEETMPC_CONFIG_DIR "/missions/circle20.yaml").drones.size(), 20u);
}

TEST(ServiceConfig, RejectsUnknownKeyNamingIt) {
  const std::string e = configError(scenarioWith("service:\n  domian_id: 3\n"));
  EXPECT_NE(e.find("fleet.yaml: service.domian_id: unknown key"), std::string::npos) << e;
}

TEST(ServiceConfig, RejectsOutOfRangeDomain) {
  const std::string e = configError(scenarioWith("service:\n  domain_id: 400\n"));
  EXPECT_NE(e.find("service.domain_id: must be an integer in [0, 230], got '400'"),
            std::string::npos)
      << e;
}

TEST(ServiceConfig, RejectsNonNumberAndNonFinite) {
  EXPECT_NE(configError(scenarioWith("service:\n  watchdog: soon\n"))
                .find("service.watchdog: must be a number"),
            std::string::npos);
  EXPECT_NE(configError(scenarioWith("service:\n  state_rate: .inf\n")).find("must be finite"),
            std::string::npos);
}

// The security issue's accepted service values: each refused naming the file, the key, the value
// and the range.
TEST(ServiceConfig, RejectsValuesOutsideTheDocumentedRanges) {
  const std::pair<const char*, const char*> cases[] = {
      {"  watchdog: 1e6\n", "fleet.yaml: service.watchdog: must be in (0, 5] s, got '1e6'"},
      {"  stale_after: 1e6\n", "fleet.yaml: service.stale_after: must be in (0, 5] s, got '1e6'"},
      {"  control_period: 10\n",
       "fleet.yaml: service.control_period: must be in [0.005, 1] s, got '10'"},
      {"  state_rate: 5000\n",
       "fleet.yaml: service.state_rate: must be in [1, 1000] Hz, got '5000'"},
      {"  state_timeout: 100\n",
       "fleet.yaml: service.state_timeout: must be in (0, 60] s, got '100'"},
      {"  liveliness_lease: 1e6\n",
       "fleet.yaml: service.liveliness_lease: must be in (0, 60] s, got '1e6'"},
      {"  sim_latency: 5\n", "fleet.yaml: service.sim_latency: must be in [0, 1] s, got '5'"},
      {"  limits: {max_speed: 1e9}\n",
       "fleet.yaml: service.limits.max_speed: must be in (0, 100] m/s, got '1e9'"},
      {"  limits: {max_abs_position: 1e9}\n",
       "fleet.yaml: service.limits.max_abs_position: must be in (0, 10000] m, got '1e9'"},
      {"  topic_prefix: ''\n", "fleet.yaml: service.topic_prefix: must be 1 to 64 characters"},
      {"  topic_prefix: aaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaa\n",
       "fleet.yaml: service.topic_prefix: must be 1 to 64 characters, got 'aaaa"},
      {"  ros2: {prefix: ''}\n", "fleet.yaml: service.ros2.prefix: must be 1 to 64 characters"},
      {"  ? [a, b]\n  : 1\n", "fleet.yaml: service: keys must be names, got a list"},
      {"  watchdog: 0.25\n  watchdog: 0.5\n", "fleet.yaml: service.watchdog: given twice (lines "},
  };
  for (const auto& [yaml, expected] : cases) {
    const std::string e = configError(scenarioWith(std::string("service:\n") + yaml));
    EXPECT_NE(e.find(expected), std::string::npos) << "for " << yaml << "got: " << e;
  }
}

// service.bridged_drones: 'all' or a list of configured drone ids; anything else names the key.
TEST(ServiceConfig, BridgedDronesAreAllOrConfiguredIds) {
  const FleetConfig none = parseFleetConfig(scenarioWith(""), "fleet.yaml");
  EXPECT_FALSE(none.service.bridged(0));
  const FleetConfig all =
      parseFleetConfig(scenarioWith("service:\n  bridged_drones: all\n"), "fleet.yaml");
  EXPECT_TRUE(all.service.bridged(0));
  const FleetConfig listed =
      parseFleetConfig(scenarioWith("service:\n  bridged_drones: [0]\n"), "fleet.yaml");
  EXPECT_TRUE(listed.service.bridged(0));
  EXPECT_FALSE(listed.service.bridged(1));
  const std::pair<const char*, const char*> cases[] = {
      {"  bridged_drones: [7]\n",
       "fleet.yaml: service.bridged_drones: drone 7 is not a configured drone"},
      {"  bridged_drones: [0, 0]\n", "fleet.yaml: service.bridged_drones: drone 0 is listed twice"},
      {"  bridged_drones: some\n",
       "fleet.yaml: service.bridged_drones: must be 'all' or a list of drone ids, got 'some'"},
      {"  bridged_drones: [x]\n",
       "fleet.yaml: service.bridged_drones[0]: must be an integer, got 'x'"},
  };
  for (const auto& [yaml, expected] : cases) {
    const std::string e = configError(scenarioWith(std::string("service:\n") + yaml));
    EXPECT_NE(e.find(expected), std::string::npos) << "for " << yaml << "got: " << e;
  }
}

// Given 64 drones with 200 stages, kmax 100 and init_kmax 500 (the members' OCP alone fits), when
// the service reads it, then it is refused: with silent drones carried as obstacles the OCP could
// outgrow the limit while serve runs.
TEST(ServiceConfig, RefusesAnOcpThatCouldOutgrowTheLimitWhileServing) {
  std::string yaml =
      "name: big\nduration: 10\n"
      "solver: {stages: 200, kmax: 100, init_kmax: 500, horizon: 1.0}\n"
      "drones:\n";
  for (int i = 0; i < 64; ++i) {
    // An 8 x 8 grid, 3 m apart: inside the default arena (+-100 m).
    yaml += "  - {id: " + std::to_string(i) + ", initial_state: [" + std::to_string(3 * (i % 8)) +
            ", " + std::to_string(3 * (i / 8)) +
            ", 1, 0, 0, 0], targets: [{t: 0, state: [0, 0, 1, 0]}]}\n";
  }
  EXPECT_NO_THROW(parseScenario(yaml, "big.yaml"));
  const std::string e = configError(yaml);
  EXPECT_NE(e.find("fleet.yaml: solver: the service's OCP would need up to "), std::string::npos)
      << e;
  EXPECT_NE(e.find("64 configured drones"), std::string::npos) << e;
}

TEST(Mission, RejectsAKeyGivenTwice) {
  try {
    parseMission("name: m\nname: n\ndrones: []\n", "m.yaml");
    FAIL() << "accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("m.yaml: name: given twice (lines 1 and 2)"),
              std::string::npos)
        << e.what();
  }
}

// Every shipped fleet configuration (every config/*.yaml with a service: section) still loads.
TEST(ServiceConfig, EveryShippedFleetConfigLoads) {
  int loaded = 0;
  for (const auto& entry : std::filesystem::directory_iterator(FLEETMPC_CONFIG_DIR)) {
    if (entry.path().extension() != ".yaml") continue;
    std::ifstream in(entry.path());
    std::stringstream ss;
    ss << in.rdbuf();
    if (ss.str().find("\nservice:") == std::string::npos) continue;
    SCOPED_TRACE(entry.path().string());
    EXPECT_NO_THROW(loadFleetConfig(entry.path().string()));
    ++loaded;
  }
  EXPECT_GE(loaded, 4);
}

// Every shipped mission (config/missions/) loads, and names drones that a shipped fleet has.
TEST(Mission, EveryShippedMissionLoads) {
  int loaded = 0;
  for (const auto& entry : std::filesystem::directory_iterator(FLEETMPC_CONFIG_DIR "/missions")) {
    if (entry.path().extension() != ".yaml") continue;
    SCOPED_TRACE(entry.path().string());
    EXPECT_FALSE(loadMission(entry.path().string()).drones.empty());
    ++loaded;
  }
  EXPECT_GE(loaded, 5);
}

TEST(ServiceConfig, RejectsTimeoutBelowStaleLimit) {
  const std::string e =
      configError(scenarioWith("service:\n  stale_after: 2\n  state_timeout: 1\n"));
  EXPECT_NE(e.find("service.state_timeout: must be in [stale_after (2"), std::string::npos) << e;
}

TEST(ServiceConfig, RejectsBadRosFlag) {
  const std::string e = configError(scenarioWith("service:\n  ros2: {cmd_vel: maybe}\n"));
  EXPECT_NE(e.find("service.ros2.cmd_vel: must be true or false"), std::string::npos) << e;
}

TEST(ServiceConfig, RejectsALeaseShorterThanTwoStatePeriods) {
  const std::string e =
      configError(scenarioWith("service:\n  state_rate: 1\n  liveliness_lease: 0.5\n"));
  EXPECT_NE(e.find("service.liveliness_lease: must be at least two state periods"),
            std::string::npos)
      << e;
}

TEST(ServiceConfig, AMapIsReadFromItsFileNeverIgnored) {
  // From text there is nothing to resolve the map's path against: refused, not dropped.
  const std::string e = configError(scenarioWith("map: {spec: maps/paper_pillar.yaml}\n"));
  EXPECT_NE(e.find("fleet.yaml: map: a fleet configuration with a map must be read from its file"),
            std::string::npos)
      << e;
  // From the file, the manager's controller gets the map term for every drone.
  const FleetConfig c = loadFleetConfig(FLEETMPC_CONFIG_DIR "/factory_map.yaml");
  ASSERT_EQ(c.drone_costs.size(), 1u);
  EXPECT_NE(c.map_source.find("factory_shelves.yaml"), std::string::npos) << c.map_source;
  DynamicFleet f(c.scenario, c.drone_costs);
  ASSERT_TRUE(f.setMembers({0, 1}, 0));
  std::vector<int> mapped;  // the drones' position offsets in the map terms
  for (const CostTermPtr& t : f.controller().problem().costs()) {
    if (const auto* m = dynamic_cast<const MapAvoidanceCost*>(t.get())) {
      mapped.insert(mapped.end(), m->positionOffsets().begin(), m->positionOffsets().end());
    }
  }
  const auto& blocks = f.controller().problem().blocks();
  EXPECT_EQ(mapped, (std::vector<int>{blocks[0].x_offset, blocks[1].x_offset}));
  // The manager's arena (its targets' check) is the floor arena cut to the map's volume, the hall
  // of config/maps/factory_shelves.yaml, and each drone's wall term keeps it shrunk by the margin.
  EXPECT_EQ(c.scenario.arena.min, Vec3(0, 0, 0));
  EXPECT_EQ(c.scenario.arena.max, Vec3(20, 10, 3));
  EXPECT_EQ(c.scenario.arena.face_owner[3], "map volume");
  int walls = 0;
  for (const CostTermPtr& t : f.controller().problem().costs()) {
    if (const auto* w = dynamic_cast<const BoxWallCost*>(t.get())) {
      ++walls;
      EXPECT_LT((w->upper() - Vec3(19.7, 9.7, 2.7)).norm(), 1e-12);
    }
  }
  EXPECT_EQ(walls, 2);
}

TEST(ServiceConfig, ScenarioErrorsStillReported) {
  const std::string e = configError("name: x\nduration: 1\n");
  EXPECT_NE(e.find("drones: missing required key"), std::string::npos) << e;
}

TEST(Mission, CommittedPaperSquareEqualsTableI) {
  const Mission m = loadMission(FLEETMPC_CONFIG_DIR "/missions/paper_square.yaml");
  const Scenario sc = loadScenario(FLEETMPC_CONFIG_DIR "/paper_square.yaml");
  ASSERT_EQ(m.drones.size(), 1u);
  ASSERT_EQ(m.drones[0].steps.size(), sc.drones[0].targets.size());
  for (std::size_t k = 0; k < m.drones[0].steps.size(); ++k) {
    EXPECT_DOUBLE_EQ(m.drones[0].steps[k].t, sc.drones[0].targets[k].t);
    EXPECT_TRUE(m.drones[0].steps[k].state.isApprox(sc.drones[0].targets[k].state));
  }
  EXPECT_EQ(loadMission(FLEETMPC_CONFIG_DIR "/missions/swap4.yaml").drones.size(), 4u);
}

TEST(Mission, RejectsTimesThatDoNotIncrease) {
  try {
    parseMission(
        "name: m\ndrones:\n  - id: 0\n    targets: [{t: 1, state: [0,0,1,0]}, {t: 1, state: "
        "[1,0,1,0]}]\n",
        "m.yaml");
    FAIL() << "accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("m.yaml: drones[0].targets[1].t: must increase"),
              std::string::npos)
        << e.what();
  }
}

TEST(Mission, RejectsWrongStateSize) {
  EXPECT_THROW(
      parseMission("name: m\ndrones:\n  - id: 0\n    targets: [{t: 0, state: [0,0]}]\n", "m.yaml"),
      ConfigError);
}

TEST(TargetPosition, ParsesThreeOrFourNumbers) {
  EXPECT_TRUE(parsePosition("1,2,3").isApprox((Vec6() << 1, 2, 3, 0, 0, 0).finished()));
  EXPECT_TRUE(parsePosition("1,-2.5,3,0.5").isApprox((Vec6() << 1, -2.5, 3, 0.5, 0, 0).finished()));
}

TEST(TargetPosition, RejectsMalformedText) {
  for (const char* bad : {"", "1,2", "1,2,3,4,5", "1,,3", "a,b,c", "1,2,nan", "1,2,3,", "1 2 3"}) {
    EXPECT_THROW(parsePosition(bad), InputError) << bad;
  }
}

TEST(SampleValidation, AcceptsFiniteStateInRange) {
  char why[96] = "";
  EXPECT_TRUE(validState(goodState(), StateLimits{}, why, sizeof why));
}

TEST(SampleValidation, RejectsNaNInfAndOutOfRange) {
  char why[96];
  fleetmpc_msg_DroneState s = goodState();
  s.z = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(validState(s, StateLimits{}, why, sizeof why));
  EXPECT_STREQ(why, "z is NaN");
  s = goodState();
  s.vx = std::numeric_limits<double>::infinity();
  EXPECT_FALSE(validState(s, StateLimits{}, why, sizeof why));
  EXPECT_STREQ(why, "vx is infinite");
  s = goodState();
  s.x = 1e9;
  EXPECT_FALSE(validState(s, StateLimits{}, why, sizeof why));
  EXPECT_STREQ(why, "x = 1e+09 outside +-100");
}

TEST(SequenceFilter, DiscardsOldAndCountsGaps) {
  SequenceFilter f;
  EXPECT_EQ(f.check(5, 1), SequenceFilter::Verdict::kAccept);
  EXPECT_EQ(f.check(3, 1), SequenceFilter::Verdict::kOld);
  EXPECT_EQ(f.check(5, 1), SequenceFilter::Verdict::kOld);
  EXPECT_EQ(f.check(8, 1), SequenceFilter::Verdict::kAccept);
  EXPECT_EQ(f.discardedOld(), 2u);
  EXPECT_EQ(f.gaps(), 2u);  // 6 and 7 missing
}

TEST(SequenceFilter, NewWriterRestartsTheStream) {
  SequenceFilter f;
  EXPECT_EQ(f.check(100, 1), SequenceFilter::Verdict::kAccept);
  EXPECT_EQ(f.check(1, 2), SequenceFilter::Verdict::kAccept);  // a restarted simulator
  EXPECT_EQ(f.discardedOld(), 0u);
}

namespace {

// paper_square's drone 0 plus a copy with id 7, 3 m away in y.
Scenario twoDrones() {
  const Scenario sc = loadScenario(FLEETMPC_CONFIG_DIR "/paper_square.yaml");
  Scenario two = sc;
  two.drones.push_back(sc.drones[0]);
  two.drones[1].id = 7;
  two.drones[1].initial_state << 0, 3, 1, 0, 0, 0;
  return two;
}

// Drone `member`'s planned inputs, stage after stage.
Vec plannedInputs(const FleetController& c, int member) {
  const int nu = c.problem().nu(), off = c.problem().blocks()[member].u_offset;
  const int stages = c.solver().stages();
  Vec u(4 * stages);
  for (int k = 0; k < stages; ++k)
    u.segment<4>(4 * k) = c.solver().inputs().segment<4>(k * nu + off);
  return u;
}

}  // namespace

TEST(DynamicFleet, ResizesInPlaceAndRebuildsOnlyForANewObstacleSlot) {
  DynamicFleet f(twoDrones());
  EXPECT_EQ(f.specIndex(7), 1);
  EXPECT_EQ(f.specIndex(99), -1);
  EXPECT_TRUE(f.setMembers({0}, 0));
  EXPECT_FALSE(f.setMembers({0}, 0));
  EXPECT_EQ(f.controller().droneCount(), 1);
  EXPECT_EQ(f.rebuilds(), 1);
  EXPECT_TRUE(f.setMembers({1, 0}, 0));  // drone 7 joins: appended, in place
  EXPECT_EQ(f.controller().droneCount(), 2);
  EXPECT_EQ(f.members(), (std::vector<int>{0, 1}));
  EXPECT_FALSE(f.setMembers({0, 1}, 0));  // a set: the order does not matter
  EXPECT_EQ(f.rebuilds(), 1);
  EXPECT_EQ(f.inPlaceResizes(), 1);
  // Drone 0 turns stale: a static obstacle for drone 7, and the first obstacle slot (rebuild).
  EXPECT_TRUE(f.setMembers({1}, 1));
  EXPECT_EQ(f.controller().droneCount(), 1);
  EXPECT_EQ(f.rebuilds(), 2);
  EXPECT_EQ(f.obstacleSlots(), 1);
  const Vec6 x = (Vec6() << 0, 0, 1, 0, 0, 0).finished();
  const Vec6 obstacle = (Vec6() << 3, 0, 1, 0, 0, 0).finished();
  f.setTarget(0, x);
  EXPECT_EQ(f.update(0.0, {x}, {obstacle}).info.status, SolveStatus::kOk);
  EXPECT_THROW(f.update(0.1, {x}, {}), std::invalid_argument);  // one stale drone, no obstacle
  // Fresh again, stale again: the slot stays (parked while free), no rebuild.
  EXPECT_TRUE(f.setMembers({0, 1}, 0));
  EXPECT_EQ(f.members(), (std::vector<int>{1, 0}));
  EXPECT_EQ(f.controller().droneCount(), 2);
  EXPECT_EQ(f.update(0.1, {x, (Vec6() << 0, 3, 1, 0, 0, 0).finished()}, {}).info.status,
            SolveStatus::kOk);
  EXPECT_TRUE(f.setMembers({1}, 1));
  EXPECT_EQ(f.rebuilds(), 2);
  EXPECT_EQ(f.inPlaceResizes(), 3);
  EXPECT_TRUE(f.setMembers({}, 0));
  EXPECT_TRUE(f.empty());
  EXPECT_EQ(f.controller().droneCount(), 0);
  EXPECT_TRUE(f.setMembers({1}, 0));  // nothing to keep: a fresh controller
  EXPECT_EQ(f.rebuilds(), 3);
}

// Given drone 0 flying towards a target, when drone 7 joins, then the controller is resized in
// place: drone 0's planned inputs are kept exactly (the warm start of the next update) and drone 7
// starts at hover.
TEST(DynamicFleet, JoinKeepsTheOtherDronesPlannedInputs) {
  const Scenario sc = twoDrones();
  DynamicFleet f(sc);
  ASSERT_TRUE(f.setMembers({0}, 0));
  Vec6 x0 = sc.drones[0].initial_state;
  const Vec6 target = (Vec6() << 2, 0, 1, 0, 0, 0).finished();
  f.setTarget(0, target);
  for (int k = 0; k < 5; ++k) {
    ASSERT_EQ(f.update(0.1 * k, {x0}, {}).info.status, SolveStatus::kOk);
    x0[0] += 0.02;
  }
  const Vec before = plannedInputs(f.controller(), 0);
  ASSERT_GT(before.norm(), 0.1);  // a real plan, not hover
  const FleetController* controller = &f.controller();
  ASSERT_TRUE(f.setMembers({0, 1}, 0));
  EXPECT_EQ(&f.controller(), controller) << "the controller was replaced";
  EXPECT_EQ(f.rebuilds(), 1);
  EXPECT_EQ(plannedInputs(f.controller(), 0), before);
  EXPECT_EQ(plannedInputs(f.controller(), 1).norm(), 0.0);
  f.setTarget(1, sc.drones[1].initial_state);
  const ControlOutput& out = f.update(0.5, {x0, sc.drones[1].initial_state}, {});
  EXPECT_EQ(out.info.status, SolveStatus::kOk);
  EXPECT_GT(out.commands[0][0], 0.1) << "drone 0 still heads for x = 2";
  // And drone 7 leaves again: drone 0 keeps its plan once more.
  const Vec plan = plannedInputs(f.controller(), 0);
  ASSERT_TRUE(f.setMembers({0}, 0));
  EXPECT_EQ(plannedInputs(f.controller(), 0), plan);
  EXPECT_EQ(f.rebuilds(), 1);
}

// A free obstacle slot is parked where the sigmoid is exactly zero: the solve is bit-identical to
// one without the slot.
TEST(DynamicFleet, ParkedObstacleSlotChangesNothing) {
  const Scenario sc = twoDrones();
  DynamicFleet with_slot(sc), without(sc);
  ASSERT_TRUE(with_slot.setMembers({1}, 1));  // drone 0 stale: one slot
  ASSERT_TRUE(with_slot.setMembers({1}, 0));  // drone 0 gone: the slot stays, parked
  ASSERT_EQ(with_slot.obstacleSlots(), 1);
  ASSERT_TRUE(without.setMembers({1}, 0));
  ASSERT_EQ(without.obstacleSlots(), 0);
  Vec6 x = sc.drones[1].initial_state;
  const Vec6 target = (Vec6() << 2, 2, 1.5, 0, 0, 0).finished();
  with_slot.setTarget(0, target);
  without.setTarget(0, target);
  for (int k = 0; k < 10; ++k) {
    const ControlOutput& a = with_slot.update(0.1 * k, {x}, {});
    const ControlOutput& b = without.update(0.1 * k, {x}, {});
    ASSERT_EQ(a.info.status, SolveStatus::kOk);
    // The parked slot's stages add exact zeros; the stacked problem's other sizes let the compiler
    // contract a few multiply-adds differently (last-bit differences), so equal to 1e-12.
    ASSERT_LT((a.commands[0] - b.commands[0]).cwiseAbs().maxCoeff(), 1e-12) << "update " << k;
    x.head<2>() += 0.1 * a.commands[0].head<2>();
  }
}

namespace {

// A folder of its own under the temp directory, removed at the end of the test.
struct TempDir {
  TempDir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    path = std::filesystem::temp_directory_path() /
           ("fleetmpc_journal_" + std::string(info->name()) + "_" + std::to_string(getpid()));
    std::filesystem::remove_all(path);
    std::filesystem::create_directories(path);
  }
  ~TempDir() { std::filesystem::remove_all(path); }
  std::filesystem::path path;
};

std::string journalError(const std::string& path) {
  try {
    Journal j;
    loadJournal(path, &j);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

// Given targets and scheduled steps of two drones (values that print with many digits), when the
// journal is written atomically and read back, then every value is bit-identical and no
// temporary file is left.
TEST(Journal, RoundTripKeepsTargetsAndPendingSteps) {
  TempDir dir;
  Journal j;
  JournalDrone a;
  a.id = 3;
  a.has_target = true;
  a.target << 0.1, -2.0 / 3.0, 1.5, M_PI, 1e-300, -0.0;
  a.pending.push_back({1765000000123456789LL, (Vec6() << 1, 2, 3, 0.25, 0, 0).finished()});
  a.pending.push_back({1765000001123456789LL, (Vec6() << -1, 1.0 / 7.0, 2, -3, 0.5, 0).finished()});
  JournalDrone b;  // steps only: the current target is still the hold where it joined
  b.id = 0;
  b.pending.push_back({0, (Vec6() << 4, 5, 6, 0, 0, 0).finished()});
  j.drones = {a, b};
  const std::string path = (dir.path / "sub" / "m.journal").string();
  std::string error;
  ASSERT_TRUE(writeFileAtomically(path, formatJournal(j), &error)) << error;
  EXPECT_FALSE(std::filesystem::exists(path + ".tmp"));

  Journal got;
  ASSERT_TRUE(loadJournal(path, &got));
  ASSERT_EQ(got.drones.size(), 2u);
  for (std::size_t i = 0; i < 2; ++i) {
    const JournalDrone& e = j.drones[i];
    const JournalDrone& g = got.drones[i];
    EXPECT_EQ(g.id, e.id);
    EXPECT_EQ(g.has_target, e.has_target);
    if (e.has_target) {
      EXPECT_EQ(g.target, e.target);
    }
    ASSERT_EQ(g.pending.size(), e.pending.size());
    for (std::size_t k = 0; k < e.pending.size(); ++k) {
      EXPECT_EQ(g.pending[k].start_ns, e.pending[k].start_ns);
      EXPECT_EQ(g.pending[k].state, e.pending[k].state);
    }
  }
  EXPECT_EQ(formatJournal(got), formatJournal(j));
  // The first line names the format and its version.
  EXPECT_EQ(formatJournal(j).rfind("fleetmpc-journal: 1\n", 0), 0u);
}

// Given no journal yet, loading it is a first start (false), not an error.
TEST(Journal, MissingFileIsAFirstStart) {
  TempDir dir;
  Journal j;
  EXPECT_FALSE(loadJournal((dir.path / "none.journal").string(), &j));
  EXPECT_TRUE(j.drones.empty());
}

// Given a corrupt journal (a target of 2 numbers, bad YAML, a foreign file, another version, an
// empty file), loading it throws a ConfigError naming the file and the fault.
TEST(Journal, CorruptJournalIsAnErrorNamingTheFileAndTheFault) {
  TempDir dir;
  const struct {
    const char* text;
    const char* fault;
  } cases[] = {
      {"fleetmpc-journal: 1\ndrones:\n  - id: 0\n    target: [1, 2]\n    pending: []\n",
       "drones[0].target: must be a list of 6 numbers"},
      {"fleetmpc-journal: 1\ndrones: [ {id: 0, pending: [ {start_ns: 5, state: [1, 2",
       "not valid YAML"},
      {"name: a scenario\ndrones: []\n", "not a fleetmpc journal"},
      {"fleetmpc-journal: 2\ndrones: []\n", "version 2, this fleetmpc reads version 1"},
      {"", "not a fleetmpc journal"},
      {"fleetmpc-journal: 1\ndrones:\n  - id: 0\n    target: [1, 2, .nan, 0, 0, 0]\n"
       "    pending: []\n",
       "drones[0].target[2]: not finite"},
      {"fleetmpc-journal: 1\ndrones:\n  - id: 0\n    pending:\n"
       "      - {start_ns: 9, state: [0, 0, 1, 0, 0, 0]}\n"
       "      - {start_ns: 5, state: [0, 0, 1, 0, 0, 0]}\n",
       "drones[0].pending[1].start_ns: before the step ahead of it"},
  };
  int i = 0;
  for (const auto& c : cases) {
    const std::string path = (dir.path / ("bad" + std::to_string(i++) + ".journal")).string();
    std::ofstream(path) << c.text;
    const std::string e = journalError(path);
    EXPECT_NE(e.find(path + ": journal: "), std::string::npos) << e;
    EXPECT_NE(e.find(c.fault), std::string::npos) << "expected '" << c.fault << "' in: " << e;
  }
}

// Given a journal with an entry for a drone the fleet configuration does not have, when it is
// resumed, then that entry is dropped with a warning naming the drone and the others are kept.
TEST(Journal, EntryForAnUnknownDroneIsDroppedWithAWarning) {
  Journal j;
  JournalDrone known, unknown;
  known.id = 1;
  known.has_target = true;
  known.target << 1, 2, 3, 0, 0, 0;
  unknown.id = 7;
  unknown.has_target = true;
  unknown.target << 4, 5, 6, 0, 0, 0;
  j.drones = {unknown, known};
  const JournalResume r = resumeJournal(j, {0, 1, 2}, 1000);
  ASSERT_EQ(r.journal.drones.size(), 1u);
  EXPECT_EQ(r.journal.drones[0].id, 1);
  EXPECT_EQ(r.journal.drones[0].target, known.target);
  EXPECT_EQ(r.targets, 1);
  ASSERT_EQ(r.warnings.size(), 1u);
  EXPECT_NE(r.warnings[0].find("drone 7 is not in the fleet configuration"), std::string::npos)
      << r.warnings[0];
}

// Given a current target and three scheduled steps, when the journal is resumed between the
// second and the third start, then the second step is the current target and only the third is
// still pending; resumed before any clock (lock-step), every step stays pending.
TEST(Journal, ResumeAppliesDueStepsAndKeepsLaterOnes) {
  Journal j;
  JournalDrone d;
  d.id = 0;
  d.has_target = true;
  d.target << 9, 9, 9, 0, 0, 0;
  for (int k = 1; k <= 3; ++k)
    d.pending.push_back({100 * k, (Vec6() << k, 0, 1, 0, 0, 0).finished()});
  j.drones = {d};
  const JournalResume r = resumeJournal(j, {0}, 250);
  ASSERT_EQ(r.journal.drones.size(), 1u);
  const JournalDrone& g = r.journal.drones[0];
  EXPECT_TRUE(g.has_target);
  EXPECT_EQ(g.target[0], 2.0);
  ASSERT_EQ(g.pending.size(), 1u);
  EXPECT_EQ(g.pending[0].start_ns, 300);
  EXPECT_EQ(r.targets, 1);
  EXPECT_EQ(r.steps, 1);
  const JournalResume later = resumeJournal(j, {0}, INT64_MIN);
  EXPECT_EQ(later.journal.drones[0].target[0], 9.0);
  EXPECT_EQ(later.steps, 3);
}

// Given service.journal as a relative path in a FLEET.yaml, it is resolved against the file's
// folder; the default path follows XDG_STATE_HOME.
TEST(Journal, ConfiguredPathIsRelativeToTheConfigFile) {
  TempDir dir;
  const std::string fleet = (dir.path / "fleet.yaml").string();
  std::ofstream(fleet) << scenarioWith("service:\n  journal: state/m.journal\n");
  EXPECT_EQ(loadFleetConfig(fleet).service.journal, (dir.path / "state" / "m.journal").string());
  setenv("XDG_STATE_HOME", dir.path.c_str(), 1);
  EXPECT_EQ(defaultJournalPath(12, 3), (dir.path / "fleetmpc" / "manager-12-3.journal").string());
  unsetenv("XDG_STATE_HOME");
}

namespace {
void collectLine(void* ctx, const char* line) {
  static_cast<std::vector<std::string>*>(ctx)->push_back(line);
}
}  // namespace

// Given a limiter of 3 lines per second per kind, when one kind fires 1000 times in 0.5 s, then 3
// lines pass and, once the window has ended, one summary counts the other 997; another drone's
// lines and another code are kinds of their own; a kind that went quiet is forgotten.
TEST(LogLimiter, PassesABurstPerKindThenOneSummaryPerWindow) {
  std::vector<std::string> lines;
  LogLimiter lim(3, 1.0, "", &collectLine, &lines);
  int passed = 0;
  for (int i = 0; i < 1000; ++i) passed += lim.allow("state_rejected", 2, 10.0 + i * 0.0005);
  EXPECT_EQ(passed, 3);
  EXPECT_TRUE(lim.allow("state_rejected", 3, 10.6));  // another drone
  EXPECT_TRUE(lim.allow("stale", 2, 10.6));           // another code
  EXPECT_TRUE(lines.empty());
  lim.flush(10.9);  // the window has not ended
  EXPECT_TRUE(lines.empty());
  lim.flush(11.2);
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0], "997 more state_rejected events for drone 2 in the last 1.2 s");
  EXPECT_EQ(lim.suppressed(), 997);
  // A new window: a burst again, and the summary comes with the next line after it ended.
  for (int i = 0; i < 10; ++i) lim.allow("state_rejected", 2, 11.3);
  EXPECT_TRUE(lim.allow("state_rejected", 2, 12.5));
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_EQ(lines[1], "7 more state_rejected events for drone 2 in the last 1.3 s");
  // Events without a drone.
  for (int i = 0; i < 6; ++i) lim.allow("resize", -1, 20.0);
  lim.flush(21.0);
  ASSERT_EQ(lines.size(), 3u);
  EXPECT_EQ(lines[2], "3 more resize events in the last 1.0 s");
}

// Given more kinds than the table holds, the rest share one slot: still bounded.
TEST(LogLimiter, KindsBeyondTheTableShareOneSlot) {
  std::vector<std::string> lines;
  LogLimiter lim(1, 1.0, "", &collectLine, &lines);
  int passed = 0;
  for (int d = 0; d < 10 * LogLimiter::kSlots; ++d) passed += lim.allow("lost", d, 5.0);
  EXPECT_EQ(passed, LogLimiter::kSlots + 1);
  lim.flush(6.0);
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0], "1151 more other events in the last 1.0 s");
}
