// DDS Security of the service (ctest label security; src/service/README.md "Security"): the
// certificates and signed documents come from tools/make-certs.sh in the fixture; real `fleetmpc`
// processes on loopback, each test on its own DDS domain (160-179), every process with a
// --duration. Cyclone 0.10.2 gives every participant of one process on one domain the security
// settings of the first: each identity the test itself takes has a domain of its own.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fcntl.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "dds_support.hpp"
#include "e2e_support.hpp"
#include "service_config.hpp"

namespace fs = std::filesystem;
using namespace fleetmpc;
using namespace fleetmpc::service;
using fleetmpc::e2e::FlightSummary;
using fleetmpc::e2e::kCli;
using fleetmpc::e2e::kConfig;
using fleetmpc::e2e::Process;
using fleetmpc::e2e::readTrajectory;
using fleetmpc::e2e::Row;
using fleetmpc::e2e::summarizeFlight;

namespace {

const std::string kMakeCerts = kConfig + "/../tools/make-certs.sh";

std::string readText(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

class SecurityE2E : public ::testing::Test {
 protected:
  // The fleet's CA (`certs`), made once for the test binary; `foreign` (another CA with the same
  // identity names) on demand.
  static void SetUpTestSuite() {
    root_ = fs::temp_directory_path() / ("fleetmpc_security_" + std::to_string(getpid()));
    fs::remove_all(root_);
    fs::create_directories(root_);
    makeCerts("certs");
  }
  static void TearDownTestSuite() { fs::remove_all(root_); }
  static void makeCerts(const std::string& name) {
    if (fs::exists(root_ / name / "governance.p7s")) return;
    const fs::path log = root_ / (name + ".log");
    const std::string cmd = kMakeCerts + " " + (root_ / name).string() +
                            " --drones 1,2,3,4 --clients operator --viewers viewer > " +
                            log.string() + " 2>&1";
    ASSERT_EQ(std::system(cmd.c_str()), 0) << readText(log);
  }

  void SetUp() override {
    ASSERT_TRUE(fs::exists(root_ / "certs" / "governance.p7s")) << "make-certs.sh failed";
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = root_ / info->name();
    fs::create_directories(dir_);
    setenv("XDG_STATE_HOME", dir_.c_str(), 1);  // serve's journal stays in the test's folder
  }
  void TearDown() override { procs_.clear(); }

  Process& start(const std::string& name, std::vector<std::string> args) {
    args.insert(args.begin(), kCli);
    procs_.push_back(std::make_unique<Process>(args, (dir_ / (name + ".log")).string()));
    return *procs_.back();
  }
  /// config/fleet_swap4.yaml with `service.security.folder: certs` (the folder in root_).
  std::string securedSwap4(const std::string& certs, const std::string& name = "fleet.yaml") {
    const fs::path p = dir_ / name;
    std::ofstream(p) << readText(kConfig + "/fleet_swap4.yaml")
                     << "  security:\n    folder: " << (root_ / certs).string() << "\n";
    return p.string();
  }
  static SecurityFiles identity(const std::string& certs, const std::string& name) {
    ServiceSettings s;
    s.security.folder = (root_ / certs).string();
    s.identity = name;
    return resolveSecurity(s, "");
  }

  static fs::path root_;
  fs::path dir_;
  std::vector<std::unique_ptr<Process>> procs_;
};
fs::path SecurityE2E::root_;

// The message of the error an endpoint's creation throws; empty when it was created.
template <class Make>
std::string creationError(Make make) {
  try {
    Entity e = make();
    return "";
  } catch (const std::runtime_error& e) {
    return e.what();
  }
}

int publicationMatches(dds_entity_t writer) {
  dds_publication_matched_status_t st{};
  dds_get_publication_matched_status(writer, &st);
  return static_cast<int>(st.total_count);
}

// Writes, every 10 ms for duration_s, the state of drones 1-4 at their swap4 start (valid
// samples) in the default and the drones' partitions, and tracking commands for them.
void writeAsUnsecured(int domain, double duration_s, int* state_matches, int* command_matches) {
  FleetTopics plain(domain, TopicNames{});
  std::vector<Entity> state_writers;
  state_writers.push_back(makeStateEndpoint(plain.participant, plain.state, Role::kWriter));
  for (int id = 1; id <= 4; ++id) {
    QosOptions o;
    o.partition = droneStatePartition(id);
    state_writers.push_back(makeStateEndpoint(plain.participant, plain.state, Role::kWriter, o));
  }
  Entity commands = makeCommandEndpoint(plain.participant, plain.command, Role::kWriter);
  const double corner[4][2] = {{-2, -2}, {2, -2}, {2, 2}, {-2, 2}};
  const int64_t end = monotonicNs() + static_cast<int64_t>(duration_s * 1e9);
  for (uint64_t seq = 1; monotonicNs() < end; ++seq) {
    for (int id = 1; id <= 4; ++id) {
      fleetmpc_msg_DroneState s{};
      s.drone_id = static_cast<uint32_t>(id);
      s.seq = seq;
      s.stamp_ns = wallNs();
      s.x = corner[id - 1][0];
      s.y = corner[id - 1][1];
      s.z = 1.0;
      for (const Entity& w : state_writers) dds_write(w, &s);
      fleetmpc_msg_VelocityCommand c{};
      c.drone_id = static_cast<uint32_t>(id);
      c.seq = seq;
      c.stamp_ns = wallNs();
      c.mode = fleetmpc_msg_MODE_TRACKING;
      c.u_f = 0.5;
      dds_write(commands, &c);
    }
    dds_sleepfor(DDS_MSECS(10));
  }
  *state_matches = 0;
  for (const Entity& w : state_writers) *state_matches += publicationMatches(w);
  *command_matches = publicationMatches(commands);
}

}  // namespace

// Given the swap of config/fleet_swap4.yaml with service.security on (serve as manager, sim as
// sim, mission and record as client-operator: every process its default identity), then it flies
// as the unsecured one does (ServiceE2E.RealtimeSwap4ArrivesApart): all four drones arrive within
// 5 cm, never closer than d - 2 cm.
TEST_F(SecurityE2E, RealtimeSecuredSwap4ArrivesApart) {
  const std::string domain = "160";
  const std::string fleet = securedSwap4("certs");
  Process& serve =
      start("serve", {"serve", "--config", fleet, "--domain", domain, "--duration", "40"});
  Process& sim = start("sim", {"sim", "--config", fleet, "--domain", domain, "--duration", "40"});
  Process& record =
      start("record", {"record", "--config", fleet, "--domain", domain, "--out",
                       (dir_ / "rec").string(), "--updates", "150", "--duration", "40"});
  std::this_thread::sleep_for(std::chrono::seconds(2));  // the handshakes take longer secured
  Process& mission = start("mission", {"mission", kConfig + "/missions/swap4.yaml", "--config",
                                       fleet, "--domain", domain, "--duration", "3"});
  ASSERT_EQ(record.wait(60), 0) << record.log() << serve.log();
  EXPECT_EQ(mission.wait(20), 0) << mission.log();
  sim.stop();
  EXPECT_EQ(serve.stop(), 0) << serve.log();
  EXPECT_EQ(serve.log().find("Not Allowed"), std::string::npos) << serve.log();

  const double d_des = 1.0;  // fleet_swap4.yaml pair_avoidance.d
  const FlightSummary flight = summarizeFlight(readTrajectory(dir_ / "rec" / "trajectory.csv"));
  const double min_sep = flight.min_separation;
  const std::map<int, Row>& last = flight.last;
  ASSERT_EQ(last.size(), 4u) << serve.log();
  for (const auto& [id, r] : last) {
    const double err = std::hypot(r.x - r.ref_x, r.y - r.ref_y, r.z - r.ref_z);
    EXPECT_LT(err, 0.05) << "drone " << id << " did not arrive";
    EXPECT_GT(std::abs(r.ref_x) + std::abs(r.ref_y), 3.9) << "drone " << id << " has no target";
  }
  std::printf("secured swap4 over DDS: min separation %.3f m (d_des %.2f)\n", min_sep, d_des);
  EXPECT_GE(min_sep, d_des - 0.02);
}

// Given a secured manager, when a participant without credentials writes valid states of the
// fleet's drones (in every partition) for 4 s, then none reaches it: its writers match nothing,
// no drone joins, and the status the manager publishes (read by a client) has no drone.
TEST_F(SecurityE2E, UnsecuredStatesNeverReachTheManager) {
  const int domain = 161;
  const std::string fleet = securedSwap4("certs");
  Process& serve = start(
      "serve", {"serve", "--config", fleet, "--domain", std::to_string(domain), "--duration", "8"});
  std::this_thread::sleep_for(std::chrono::seconds(1));
  int state_matches = -1, command_matches = -1;
  writeAsUnsecured(domain, 4.0, &state_matches, &command_matches);
  EXPECT_EQ(state_matches, 0);
  EXPECT_EQ(command_matches, 0);
  Process& status = start("status", {"status", "--config", fleet, "--domain",
                                     std::to_string(domain), "--once", "--wait", "5"});
  EXPECT_EQ(status.wait(20), 0) << status.log();
  EXPECT_NE(status.log().find("(no_drones, "), std::string::npos) << status.log();
  EXPECT_NE(status.log().find(", 0 drones"), std::string::npos) << status.log();
  EXPECT_EQ(serve.wait(20), 0) << serve.log();
  EXPECT_EQ(serve.log().find(": join:"), std::string::npos) << serve.log();
}

// Given a secured simulator (no manager), when a participant without credentials sends it
// tracking commands for 3 s, then the simulator takes none: a command it took would end in a
// watchdog hover when the commands stop. The same commands to an unsecured simulator do (the
// check sees a taken command).
TEST_F(SecurityE2E, UnsecuredCommandsNeverReachTheSimulator) {
  const std::string secured = securedSwap4("certs");
  const std::string plain = kConfig + "/fleet_swap4.yaml";
  Process& sim = start("sim", {"sim", "--config", secured, "--domain", "162", "--duration", "6"});
  Process& control =
      start("control", {"sim", "--config", plain, "--domain", "163", "--duration", "6"});
  std::this_thread::sleep_for(std::chrono::seconds(1));
  int s162 = -1, c162 = -1, s163 = -1, c163 = -1;
  std::thread other([&] { writeAsUnsecured(163, 3.0, &s163, &c163); });
  writeAsUnsecured(162, 3.0, &s162, &c162);
  other.join();
  ASSERT_EQ(sim.wait(20), 0) << sim.log();
  ASSERT_EQ(control.wait(20), 0) << control.log();
  EXPECT_EQ(c162, 0);
  EXPECT_NE(sim.log().find(", 0 watchdog hovers"), std::string::npos) << sim.log();
  EXPECT_GE(c163, 1);
  EXPECT_EQ(control.log().find(" 0 watchdog hovers"), std::string::npos) << control.log();
}

// Given valid identities of the fleet's CA, when one creates a writer its permissions do not
// grant, then the creation fails ("Not Allowed By Security"): a client cannot command drones
// (velocity_command) or publish a status; a read-only client cannot write targets; a drone cannot
// write targets. The grants they have work (the positive control on the same participants).
TEST_F(SecurityE2E, WritersWithoutGrantAreRefused) {
  {
    FleetTopics client(164, TopicNames{}, identity("certs", "client-operator"));
    EXPECT_NE(creationError([&] {
                return makeCommandEndpoint(client.participant, client.command, Role::kWriter);
              }).find("Not Allowed By Security"),
              std::string::npos);
    EXPECT_NE(creationError([&] {
                return makeStatusEndpoint(client.participant, client.status, Role::kWriter);
              }).find("Not Allowed By Security"),
              std::string::npos);
    EXPECT_EQ(creationError([&] {
                return makeTargetEndpoint(client.participant, client.target, Role::kWriter);
              }),
              "");
  }
  {
    FleetTopics viewer(165, TopicNames{}, identity("certs", "client-viewer"));
    EXPECT_NE(creationError([&] {
                return makeTargetEndpoint(viewer.participant, viewer.target, Role::kWriter);
              }).find("Not Allowed By Security"),
              std::string::npos);
    EXPECT_NE(creationError([&] {
                return makeStatusEndpoint(viewer.participant, viewer.status, Role::kWriter);
              }).find("Not Allowed By Security"),
              std::string::npos);
    EXPECT_EQ(creationError([&] {
                return makeStatusEndpoint(viewer.participant, viewer.status, Role::kReader);
              }),
              "");
  }
  {
    FleetTopics drone(166, TopicNames{}, identity("certs", "drone-1"));
    EXPECT_NE(creationError([&] {
                return makeTargetEndpoint(drone.participant, drone.target, Role::kWriter);
              }).find("Not Allowed By Security"),
              std::string::npos);
    EXPECT_NE(creationError([&] {
                return makeCommandEndpoint(drone.participant, drone.command, Role::kWriter);
              }).find("Not Allowed By Security"),
              std::string::npos);
  }
  {
    FleetTopics manager(167, TopicNames{}, identity("certs", "manager"));
    EXPECT_EQ(creationError([&] {
                return makeCommandEndpoint(manager.participant, manager.command, Role::kWriter);
              }),
              "");
    QosOptions o;
    o.partition = droneStatePartition(1);
    EXPECT_NE(creationError([&] {
                return makeStateEndpoint(manager.participant, manager.state, Role::kWriter, o);
              }).find("Not Allowed By Security"),
              std::string::npos)
        << "the manager must not speak for a drone";
  }
}

// Given drone-2's identity, when it creates a state writer in drone 1's partition (or in the
// default one, or in all), then the creation fails; in its own partition it succeeds. When it
// writes there states naming drone 1 and drone 2, the secured manager takes drone 2's only (a
// state_rejected event for drone 2; drone 1 never joins). A simulator of the four drones run as
// drone-2 stops with the error.
TEST_F(SecurityE2E, DroneCannotWriteAnotherDronesState) {
  {
    FleetTopics drone(168, TopicNames{}, identity("certs", "drone-2"));
    for (const std::string& partition :
         {droneStatePartition(1), std::string(), std::string(kAllDroneStatePartitions)}) {
      QosOptions o;
      o.partition = partition;
      EXPECT_NE(creationError([&] {
                  return makeStateEndpoint(drone.participant, drone.state, Role::kWriter, o);
                }).find("Not Allowed By Security"),
                std::string::npos)
          << "partition '" << partition << "'";
    }
    QosOptions own;
    own.partition = droneStatePartition(2);
    EXPECT_EQ(creationError([&] {
                return makeStateEndpoint(drone.participant, drone.state, Role::kWriter, own);
              }),
              "");
  }
  const std::string fleet = securedSwap4("certs");
  {
    Process& serve =
        start("serve", {"serve", "--config", fleet, "--domain", "172", "--duration", "6"});
    FleetTopics drone(172, TopicNames{}, identity("certs", "drone-2"));
    QosOptions own;
    own.partition = droneStatePartition(2);
    Entity writer = makeStateEndpoint(drone.participant, drone.state, Role::kWriter, own);
    ASSERT_TRUE(waitForMatch(writer, 1, 10.0)) << "drone-2 never matched the manager";
    const int64_t end = monotonicNs() + 3'000'000'000LL;
    for (uint64_t seq = 1; monotonicNs() < end; ++seq) {
      for (uint32_t id : {1u, 2u}) {
        fleetmpc_msg_DroneState st{};
        st.drone_id = id;
        st.seq = seq;
        st.stamp_ns = wallNs();
        st.x = id == 1 ? -2.0 : 2.0;
        st.y = -2.0;
        st.z = 1.0;
        dds_write(writer, &st);
      }
      dds_sleepfor(DDS_MSECS(10));
    }
    EXPECT_EQ(serve.wait(20), 0) << serve.log();
    const std::string log = serve.log();
    EXPECT_NE(log.find("drone 2: join:"), std::string::npos) << log;
    EXPECT_EQ(log.find("drone 1: join:"), std::string::npos) << log;
    EXPECT_NE(log.find("drone 2: state_rejected: a state naming another drone"), std::string::npos)
        << log;
  }
  Process& sim = start("sim", {"sim", "--config", fleet, "--domain", "169", "--identity", "drone-2",
                               "--duration", "3"});
  EXPECT_EQ(sim.wait(20), 1) << sim.log();
  EXPECT_NE(sim.log().find("create state endpoint: Not Allowed By Security"), std::string::npos)
      << sim.log();
}

// Given a manager of the fleet's CA, when a simulator and a client with identities of another CA
// (the same names, tools/make-certs.sh into another folder) run on its domain, then they never
// match it: no drone joins, the client's status reader matches nothing.
TEST_F(SecurityE2E, IdentitiesOfAnotherCaNeverMatch) {
  const int domain = 170;
  makeCerts("foreign");
  const std::string fleet = securedSwap4("certs");
  const std::string foreign = securedSwap4("foreign", "foreign.yaml");
  Process& serve = start(
      "serve", {"serve", "--config", fleet, "--domain", std::to_string(domain), "--duration", "7"});
  Process& sim = start(
      "sim", {"sim", "--config", foreign, "--domain", std::to_string(domain), "--duration", "5"});
  {
    FleetTopics client(domain, TopicNames{}, identity("foreign", "client-operator"));
    Entity status = makeStatusEndpoint(client.participant, client.status, Role::kReader);
    EXPECT_FALSE(waitForMatch(status, 1, 5.0)) << "a status reader of another CA matched";
  }
  ASSERT_EQ(sim.wait(20), 0) << sim.log();
  EXPECT_EQ(serve.wait(20), 0) << serve.log();
  EXPECT_EQ(serve.log().find(": join:"), std::string::npos) << serve.log();
  EXPECT_NE(sim.log().find("(0 samples)"), std::string::npos) << sim.log();
}

// Given service.security, when a file of the identity is missing or unreadable (or the identity
// has no files, or there is no security section for --identity), then the command stops with exit
// code 2 and names the file; it never runs unsecured.
TEST_F(SecurityE2E, MissingFilesExitTwoNamingTheFile) {
  const fs::path broken = dir_ / "broken";
  fs::copy(root_ / "certs", broken);
  fs::remove(broken / "manager.key");
  const fs::path fleet = dir_ / "fleet.yaml";
  std::ofstream(fleet) << readText(kConfig + "/fleet_swap4.yaml")
                       << "  security:\n    folder: broken\n";  // relative to the config
  Process& serve =
      start("serve", {"serve", "--config", fleet.string(), "--domain", "171", "--duration", "5"});
  EXPECT_EQ(serve.wait(20), 2) << serve.log();
  EXPECT_NE(serve.log().find((broken / "manager.key").string() + ": cannot read the private key"),
            std::string::npos)
      << serve.log();
  Process& nobody = start("nobody", {"status", "--config", fleet.string(), "--identity", "nobody",
                                     "--once", "--wait", "1"});
  EXPECT_EQ(nobody.wait(20), 2) << nobody.log();
  EXPECT_NE(nobody.log().find((broken / "nobody.crt").string()), std::string::npos) << nobody.log();
  Process& off = start("off", {"sim", "--config", kConfig + "/fleet_swap4.yaml", "--identity",
                               "sim", "--duration", "1"});
  EXPECT_EQ(off.wait(20), 2) << off.log();
  EXPECT_NE(off.log().find("no service.security"), std::string::npos) << off.log();
}

// service.security parsing: unknown keys, the identity keys together, the shared files without a
// folder, paths relative to the file.
TEST(SecurityConfig, ParsesAndResolvesRelativePaths) {
  const std::string base = readText(kConfig + "/fleet_swap4.yaml");
  auto error = [&](const std::string& extra) {
    try {
      parseFleetConfig(base + extra, "f.yaml");
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(error("  security: {folder: x, key: y}\n")
                .find("f.yaml: service.security.key: "
                      "unknown key"),
            std::string::npos);
  EXPECT_NE(error("  security: {folder: x, private_key: k}\n").find("go together"),
            std::string::npos);
  EXPECT_NE(error("  security: {identity_ca: a, permissions_ca: b}\n")
                .find("service.security.governance: missing required key"),
            std::string::npos);
  EXPECT_NE(error("  security: {}\n").find("service.security"), std::string::npos);
  EXPECT_EQ(error("  security: {identity_ca: a, permissions_ca: b, governance: g}\n"), "");

  const fs::path dir = fs::temp_directory_path() / ("fleetmpc_seccfg_" + std::to_string(getpid()));
  fs::create_directories(dir);
  std::ofstream(dir / "f.yaml") << base << "  security: {folder: certs, governance: /abs/g.p7s}\n";
  const FleetConfig c = loadFleetConfig((dir / "f.yaml").string());
  EXPECT_EQ(c.service.security.folder, (dir / "certs").string());
  EXPECT_EQ(c.service.security.governance, "/abs/g.p7s");
  fs::remove_all(dir);
}
