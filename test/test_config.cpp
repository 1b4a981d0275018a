// Bad scenario files: each fault names the file, the key and the value; the CLI exits non-zero and
// writes nothing.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

#include "fleetmpc/fleet/scenario.hpp"

namespace fleetmpc {
namespace {

const std::string kConfig = FLEETMPC_CONFIG_DIR;

std::string readFile(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string square() {
  return readFile(kConfig + "/paper_square.yaml");
}

std::string replaceOnce(std::string text, const std::string& from, const std::string& to) {
  const auto pos = text.find(from);
  EXPECT_NE(pos, std::string::npos) << from;
  if (pos != std::string::npos) text.replace(pos, from.size(), to);
  return text;
}

struct BadCase {
  std::string name, from, to;
  std::vector<std::string> message_parts;  // file, key, value
};

void PrintTo(const BadCase& c, std::ostream* os) {
  *os << c.name;
}

class BadScenario : public ::testing::TestWithParam<BadCase> {};

TEST_P(BadScenario, FailsWithFileKeyAndValue) {
  const BadCase& c = GetParam();
  const std::string text = replaceOnce(square(), c.from, c.to);
  try {
    parseScenario(text, "bad_square.yaml");
    FAIL() << "accepted: " << c.name;
  } catch (const ConfigError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("bad_square.yaml"), std::string::npos) << msg;
    for (const std::string& part : c.message_parts) {
      EXPECT_NE(msg.find(part), std::string::npos) << "'" << part << "' not in: " << msg;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(
    Faults, BadScenario,
    ::testing::Values(
        BadCase{"missing key", "duration: 35.0\n", "", {"duration", "missing"}},
        BadCase{"unknown key",
                "duration: 35.0\n",
                "duration: 35.0\nduraton: 3\n",
                {"duraton", "unknown"}},
        BadCase{"wrong type", "kmax: 10 ", "kmax: ten ", {"solver.kmax", "'ten'"}},
        BadCase{"negative horizon", "horizon: 1.0", "horizon: -1.0", {"solver.horizon", "'-1.0'"}},
        BadCase{"N = 0", "stages: 10", "stages: 0", {"solver.stages", "'0'"}},
        BadCase{"non-finite", "zeta: 10.0", "zeta: .nan", {"solver.zeta", "'.nan'"}},
        BadCase{"gmres tolerance 1",
                "kmax: 10 ",
                "gmres_tolerance: 1\n  kmax: 10 ",
                {"solver.gmres_tolerance", "'1'", "[0, 1)"}},
        BadCase{"corrector kmax 0",
                "max_correctors: 2",
                "corrector_kmax: 0\n  max_correctors: 2",
                {"solver.corrector_kmax", "'0'"}},
        BadCase{"corrector kmax above kmax",
                "max_correctors: 2",
                "corrector_kmax: 11\n  max_correctors: 2",
                {"solver.corrector_kmax", "must be <= solver.kmax (10)", "got 11"}},
        BadCase{"linearized products not a boolean",
                "max_correctors: 2",
                "linearized_products: maybe\n  max_correctors: 2",
                {"solver.linearized_products", "'maybe'"}},
        BadCase{"threads 0",
                "max_correctors: 2",
                "threads: 0\n  max_correctors: 2",
                {"solver.threads", "'0'"}},
        BadCase{"threads 65",
                "max_correctors: 2",
                "threads: 65\n  max_correctors: 2",
                {"solver.threads", "'65'"}},
        BadCase{"unknown solver mode",
                "max_correctors: 2",
                "mode: fast\n  max_correctors: 2",
                {"solver.mode", "'continuation' or 'converged'", "'fast'"}},
        BadCase{"negative time budget",
                "max_correctors: 2",
                "time_budget: -0.01\n  max_correctors: 2",
                {"solver.time_budget", "'-0.01'"}},
        BadCase{"tolerance 0",
                "max_correctors: 2",
                "tolerance: 0\n  max_correctors: 2",
                {"solver.tolerance", "'0'"}},
        BadCase{"infinite target",
                "{t: 8.4,  state: [-1, -1,",
                "{t: 8.4,  state: [-1, .inf,",
                {"drones[0].targets[1].state[1]", "'.inf'"}},
        BadCase{"short state",
                "initial_state: [-1, 1, 1, 0, 0, 0]",
                "initial_state: [-1, 1, 1]",
                {"drones[0].initial_state", "3"}},
        BadCase{"unsorted targets", "{t: 13.4,", "{t: 5.0,", {"drones[0].targets[2].t", "'5.0'"}},
        BadCase{"unknown bound method",
                "dummy_floor: 0.03",
                "method: magic\n      dummy_floor: 0.03",
                {"drones[0].bounds.method", "'magic'"}},
        BadCase{"dummy floor out of range",
                "dummy_floor: 0.03",
                "dummy_floor: 1.5",
                {"drones[0].bounds.dummy_floor", "'1.5'"}},
        BadCase{"arena min not below max",
                "\ndrones:",
                "\narena: {min: [-2, -2, 3], max: [2, 2, 1]}\ndrones:",
                {"arena.min[2]", "must be below arena.max[2] (1), got 3"}},
        BadCase{"arena unknown key",
                "\ndrones:",
                "\narena: {min: [-2, -2, 0], wal_weight: 3}\ndrones:",
                {"arena.wal_weight", "unknown key"}},
        BadCase{"arena negative margin",
                "\ndrones:",
                "\narena: {margin: -0.1}\ndrones:",
                {"arena.margin", "'-0.1'"}},
        BadCase{"arena margin wider than the box",
                "\ndrones:",
                "\narena: {min: [-3, -3, 0], max: [3, 3, 0.5]}\ndrones:",
                {"arena.margin", "half the arena's extent in z (0.25)"}},
        BadCase{"arena zero wall weight",
                "\ndrones:",
                "\narena: {wall_weight: 0}\ndrones:",
                {"arena.wall_weight", "'0'"}},
        BadCase{"target below the floor",
                "{t: 8.4,  state: [-1, -1, 1,",
                "{t: 8.4,  state: [-1, -1, -0.5,",
                {"drones[0].targets[1]: z = -0.5 below the arena floor 0.3 (arena.min z 0 + "
                 "margin 0.3)"}},
        BadCase{"start beyond a wall",
                "\ndrones:",
                "\narena: {min: [-1.2, -3, 0], max: [3, 3, 3]}\ndrones:",
                {"drones[0].initial_state: x = -1 beyond arena min x -0.9 (arena.min x -1.2 + "
                 "margin 0.3)"}},
        BadCase{"target above the ceiling",
                "\ndrones:",
                "\narena: {min: [-3, -3, 0], max: [3, 3, 1.2], margin: 0.25}\ndrones:",
                {"drones[0].initial_state: z = 1 above the arena ceiling 0.95 (arena.max z 1.2 - "
                 "margin 0.25)"}},

        BadCase{"not yaml", "drones:", "drones: [", {"YAML"}},
        // The security issue's accepted values: file, key, value and range in the message.
        BadCase{"duplicate top-level key",
                "duration: 35.0\n",
                "duration: 35.0\nduration: 70.0\n",
                {"duration: given twice (lines 4 and 5)"}},
        BadCase{"duplicate nested key",
                "kmax: 10 ",
                "kmax: 10\n  kmax: 20 ",
                {"solver.kmax: given twice (lines"}},
        BadCase{"horizon 1e300",
                "horizon: 1.0",
                "horizon: 1e300",
                {"solver.horizon: must be in (0, 10] s, got '1e300'"}},
        BadCase{"stages 1000000",
                "stages: 10",
                "stages: 1000000",
                {"solver.stages: must be an integer in [1, 200], got '1000000'"}},
        BadCase{"fd_step 1e-320",
                "fd_step: 0.001",
                "fd_step: 1e-320",
                {"solver.fd_step: must be in [1e-9, 0.1] s, got '1e-320'"}},
        BadCase{"kmax 1000", "kmax: 10 ", "kmax: 1000 ", {"solver.kmax", "[1, 100]", "'1000'"}},
        BadCase{"sampling period 10 s",
                "sampling_period: 0.1",
                "sampling_period: 10",
                {"solver.sampling_period: must be in [0.001, 1] s, got '10'"}},
        BadCase{"sigmoid b 1e300",
                "duration: 35.0\n",
                "duration: 35.0\npair_avoidance: {b: 1e300}\n",
                {"pair_avoidance.b: must be in (0, 10000], got '1e300'"}},
        BadCase{"sigmoid d 100 m",
                "duration: 35.0\n",
                "duration: 35.0\npair_avoidance: {d: 100}\n",
                {"pair_avoidance.d: must be in (0, 50] m, got '100'"}},
        BadCase{"model b_f 1e21",
                "b_f: 1.458",
                "b_f: 1e21",
                {"drones[0].model.b_f: must be in (0, 50] per unit command, got '1e21'"}},
        BadCase{"model b_f 0", "b_f: 1.458", "b_f: 0", {"drones[0].model.b_f", "(0, 50]", "'0'"}},
        BadCase{"model a_f -100",
                "a_f: -0.5092",
                "a_f: -100",
                {"drones[0].model.a_f: must be in [-50, 50] 1/s, got '-100'"}},
        BadCase{"model type unknown",
                "model: {a_z",
                "model: {type: quad9, a_z",
                {"drones[0].model.type: unknown drone model type 'quad9' (registered: velocity"}},
        BadCase{"model parameter of another type",
                "model: {a_z",
                "model: {tau_z: 0.5, a_z",
                {"drones[0].model.tau_z: unknown key (allowed: a_f, a_psi, a_s, a_z, b_f, b_psi, "
                 "b_s, b_z, type)"}},
        BadCase{"plant model type",
                "duration: 35.0\n",
                "duration: 35.0\nplant: {model: {type: velocity}}\n",
                {"plant.model.type: unknown key (allowed: a_f, a_psi, a_s, a_z, b_f, b_psi, b_s, "
                 "b_z)"}},
        BadCase{"weight 1e9",
                "q: [1, 1, 1, 1, 0, 0]",
                "q: [1, 1e9, 1, 1, 0, 0]",
                {"drones[0].weights.q[1]: must be in [0, 1e6], got '1e9'"}},
        // Found by fuzz_scenario (test/fuzz/corpus/fuzz_scenario/crash_list_as_key.yaml): a list
        // as a key threw yaml-cpp's TypedBadConversion out of the loader instead of ConfigError.
        BadCase{"list as a top-level key",
                "duration: 35.0\n",
                "duration: 35.0\n? [1, 2]\n: 3\n",
                {"(top level): keys must be names, got a list (line 5)"}},
        BadCase{"list as a drone key",
                "initial_state: [-1, 1, 1, 0, 0, 0]",
                "? - {t: 20.0}\n    : 1\n    initial_state: [-1, 1, 1, 0, 0, 0]",
                {"drones[0]: keys must be names, got a list"}},
        BadCase{"duration a year",
                "duration: 35.0",
                "duration: 3.2e7",
                {"duration: must be in (0, 86400] s, got '3.2e7'"}}),
    [](const ::testing::TestParamInfo<BadCase>& info) {
      return std::regex_replace(info.param.name, std::regex("[^A-Za-z0-9]"), "_");
    });

// Every shipped scenario (config/ and its subfolders, with its map): test_cli.cpp,
// ShippedConfigs.EveryScenarioWithItsMapAndEveryMapSpecLoads.

// Given settings within every range whose OCP is still too big (100 drones, 200 stages, a GMRES
// basis of 501 vectors for the initial solve: ~330 MiB), when the scenario is validated, then it
// is refused with the estimate before anything is allocated.
TEST(ScenarioLimits, OcpMemoryIsEstimatedAndRefusedPastTheLimit) {
  Scenario sc = loadScenario(kConfig + "/paper_square.yaml");
  const DroneSpec one = sc.drones[0];
  sc.drones.clear();
  for (int i = 0; i < 100; ++i) {
    sc.drones.push_back(one);
    sc.drones.back().id = i;
    sc.drones.back().initial_state[0] = 3.0 * i;
  }
  sc.solver.stages = 200;
  sc.solver.init_kmax = 500;
  const double bytes = estimatedSolverBytes(600, 400, 200, sc.solver);
  EXPECT_GT(bytes, kMaxSolverBytes);
  try {
    sc.validate();
    FAIL() << "accepted an OCP of " << bytes / 1048576.0 << " MiB";
  } catch (const ConfigError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("solver: the OCP would need about 3"), std::string::npos) << msg;
    EXPECT_NE(msg.find("100 drones"), std::string::npos) << msg;
    EXPECT_NE(msg.find("limit of 256 MiB"), std::string::npos) << msg;
  }
  // The paper's OCP is a few kB.
  EXPECT_LT(estimatedSolverBytes(6, 4, 2, SolverSettings{}), 64 * 1024);
}

TEST(ScenarioLimits, DuplicateKeyDeepInAListNamesBothLines) {
  std::string text = square();
  text = replaceOnce(text, "r_slack: 0.001", "r_slack: 0.001\n      r_slack: 0.002");
  try {
    parseScenario(text, "dup.yaml");
    FAIL() << "accepted a key given twice";
  } catch (const ConfigError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("dup.yaml: drones[0].bounds.r_slack: given twice (lines "),
              std::string::npos)
        << msg;
  }
}

// Found by fuzz_scenario (corpus/fuzz_scenario/timeout_cyclic_alias.yaml): an alias inside its own
// anchor made the duplicate-key walk exponential (a 10 s timeout); and a billion-node alias bomb.
// Each list or map is walked once: both fail at once with a ConfigError.
TEST(ScenarioLimits, AliasCyclesAndAliasBombsFailFast) {
  const auto start = std::chrono::steady_clock::now();
  try {
    parseScenario("a: &a [1, 1]\nb: &b [*a, *a, *b, *b]\n" + square(), "cycle.yaml");
    FAIL() << "accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("cycle.yaml: b[2]: an alias refers to a node that "
                                         "contains it"),
              std::string::npos)
        << e.what();
  }
  std::string bomb = "a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]\n";
  for (int i = 1; i < 10; ++i) {
    const std::string p = "*a" + std::to_string(i - 1);
    bomb += "a" + std::to_string(i) + ": &a" + std::to_string(i) + " [" + p;
    for (int k = 1; k < 10; ++k) bomb += ", " + p;
    bomb += "]\n";
  }
  try {
    parseScenario(bomb + square(), "bomb.yaml");
    FAIL() << "accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("bomb.yaml: a0: unknown key"), std::string::npos)
        << e.what();
  }
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(), 2.0);
}

TEST(GoodScenario, DefaultsAreThePaperValues) {
  const Scenario sc = loadScenario(kConfig + "/paper_square.yaml");
  EXPECT_DOUBLE_EQ(sc.solver.horizon, 1.0);
  EXPECT_EQ(sc.solver.stages, 10);
  EXPECT_DOUBLE_EQ(sc.solver.fd_step, 1e-3);
  EXPECT_EQ(sc.solver.kmax, 10);
  EXPECT_DOUBLE_EQ(sc.solver.zeta, 10.0);
  EXPECT_EQ(sc.drones[0].model.type, "velocity");
  EXPECT_DOUBLE_EQ(sc.drones[0].model.parameters.at("a_f"), -0.5092);
  EXPECT_DOUBLE_EQ(sc.drones[0].targetAt(13.4)[0], 1.0);
  EXPECT_DOUBLE_EQ(sc.drones[0].targetAt(13.39)[0], -1.0);
}

// Keep-outs against the frames (drones[].radius, default an AR.Drone 2.0's 0.26 m): a keep-out
// the frames touch within is refused, naming the key, the drones and the sum; smaller frames
// given by radius make the same keep-out valid; the braking separation's default is raised to
// two frames.
TEST(ScenarioFrames, KeepOutsTheFramesTouchWithinAreRefused) {
  const std::string swap = readFile(kConfig + "/arena_swap4.yaml");
  const auto error = [](const std::string& text) {
    try {
      parseScenario(text, "frames.yaml");
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  const std::string tight = replaceOnce(swap, "b: 30, d: 1,", "b: 30, d: 0.5,");
  EXPECT_EQ(error(tight),
            "frames.yaml: pair_avoidance.d: 0.5 m is less than drones 0 and 1 (radius 0.26 + "
            "0.26 = 0.52 m): their frames touch before the keep-out (smaller frames: "
            "drones[].radius)");
  // One large frame among small ones: the two largest count.
  std::string mixed = tight;
  for (const char* id : {"  - id: 0\n", "  - id: 1\n", "  - id: 2\n", "  - id: 3\n"})
    mixed = replaceOnce(mixed, id, std::string(id) + "    radius: 0.1\n");
  EXPECT_EQ(error(mixed), "");
  EXPECT_EQ(error(replaceOnce(mixed, "    radius: 0.1\n", "    radius: 0.45\n")),
            "frames.yaml: pair_avoidance.d: 0.5 m is less than drones 0 and 1 (radius 0.45 + "
            "0.1 = 0.55 m): their frames touch before the keep-out (smaller frames: "
            "drones[].radius)");
  EXPECT_NE(error(replaceOnce(swap, "\ndrones:", "\nfailsafe: {min_separation: 0.4}\ndrones:"))
                .find("frames.yaml: failsafe.min_separation: 0.4 m is less than drones 0 and 1 "
                      "(radius 0.26 + 0.26 = 0.52 m): braking paths that far apart touch"),
            std::string::npos);
  EXPECT_DOUBLE_EQ(parseScenario(swap, "s.yaml").failsafe.min_separation, 0.52);
  EXPECT_DOUBLE_EQ(parseScenario(mixed, "s.yaml").failsafe.min_separation, 0.25);
  const std::string avoid = readFile(kConfig + "/paper_avoidance.yaml");
  EXPECT_EQ(error(replaceOnce(avoid, "b: 3.0, d: 1.0}", "b: 3.0, d: 0.2}")),
            "frames.yaml: obstacles[0].sigmoid.d: 0.2 m is less than drone 0's radius 0.26 m: "
            "its frame reaches the obstacle before the keep-out");
  EXPECT_NE(error(replaceOnce(square(), "  - id: 0\n", "  - id: 0\n    radius: 0\n"))
                .find("frames.yaml: drones[0].radius: must be in (0, 5] m"),
            std::string::npos);
}

TEST(GoodScenario, ArenaKeysAndTheDefaultFloor) {
  // Without `arena:` the arena is the floor alone (the other faces at the state limits' 100 m).
  const Scenario plain = loadScenario(kConfig + "/paper_square.yaml");
  EXPECT_EQ(plain.arena.min, Vec3(-100, -100, 0));
  EXPECT_EQ(plain.arena.max, Vec3(100, 100, 100));
  EXPECT_DOUBLE_EQ(plain.arena.margin, 0.3);
  EXPECT_GT(plain.arena.wall_weight, 0.0);
  const Scenario boxed = parseScenario(
      replaceOnce(square(), "\ndrones:",
                  "\narena: {min: [-3, -2.5, 0.2], max: [3, 2.5, 3], margin: 0.5, wall_weight: "
                  "250}\ndrones:"),
      "boxed.yaml");
  EXPECT_EQ(boxed.arena.min, Vec3(-3, -2.5, 0.2));
  EXPECT_EQ(boxed.arena.max, Vec3(3, 2.5, 3));
  EXPECT_DOUBLE_EQ(boxed.arena.margin, 0.5);
  EXPECT_DOUBLE_EQ(boxed.arena.wall_weight, 250.0);
  EXPECT_EQ(boxed.arena.innerMin(), Vec3(-2.5, -2, 0.7));
  // Only some keys: the others keep their defaults.
  const Scenario margin_only =
      parseScenario(replaceOnce(square(), "\ndrones:", "\narena: {margin: 0}\ndrones:"), "m.yaml");
  EXPECT_EQ(margin_only.arena.min, Vec3(-100, -100, 0));
  EXPECT_DOUBLE_EQ(margin_only.arena.margin, 0.0);
}

TEST(Arena, OneCheckNamesTheAxisThePointAndTheFace) {
  ArenaSettings a;
  a.min = Vec3(-3.5, -3.5, 0);
  a.max = Vec3(3.5, 3.5, 3);
  char why[128];
  EXPECT_TRUE(insideArena(a, Vec3(0, 0, 1), a.margin, why, sizeof why));
  EXPECT_STREQ(why, "");
  EXPECT_TRUE(insideArena(a, Vec3(3.2, -3.2, 0.3), a.margin, why, sizeof why));  // faces count
  EXPECT_FALSE(insideArena(a, Vec3(-2, -2, -50), a.margin, why, sizeof why));
  EXPECT_STREQ(why, "z = -50 below the arena floor 0.3 (arena.min z 0 + margin 0.3)");
  EXPECT_FALSE(insideArena(a, Vec3(99, 99, 99), a.margin, why, sizeof why));
  EXPECT_STREQ(why, "x = 99 beyond arena max x 3.2 (arena.max x 3.5 - margin 0.3)");
  EXPECT_FALSE(insideArena(a, Vec3(0, -3.4, 1), a.margin, why, sizeof why));
  EXPECT_STREQ(why, "y = -3.4 beyond arena min y -3.2 (arena.min y -3.5 + margin 0.3)");
  EXPECT_FALSE(insideArena(a, Vec3(0, 0, 2.8), a.margin, why, sizeof why));
  EXPECT_STREQ(why, "z = 2.8 above the arena ceiling 2.7 (arena.max z 3 - margin 0.3)");
  // The walls themselves (margin 0, as for states): no margin in the text.
  EXPECT_TRUE(insideArena(a, Vec3(0, 0, 0.1), 0.0, why, sizeof why));
  EXPECT_FALSE(insideArena(a, Vec3(0, 0, -0.25), 0.0, why, sizeof why));
  EXPECT_STREQ(why, "z = -0.25 below the arena floor 0");
  EXPECT_FALSE(insideArena(a, Vec3(0, std::nan(""), 1), 0.0, why, sizeof why));  // NaN: outside
  // A map's volume that is tighter owns its faces; the rest stay the arena's.
  a.intersect(Vec3(-8, -1, -0.3), Vec3(2, 12, 2.8), "map volume");
  EXPECT_EQ(a.min, Vec3(-3.5, -1, 0));
  EXPECT_EQ(a.max, Vec3(2, 3.5, 2.8));
  EXPECT_FALSE(insideArena(a, Vec3(1.9, 0, 1), a.margin, why, sizeof why));
  EXPECT_STREQ(why, "x = 1.9 beyond map volume max x 1.7 (map volume max x 2 - margin 0.3)");
  EXPECT_FALSE(insideArena(a, Vec3(0, 0, 0.2), a.margin, why, sizeof why));
  EXPECT_STREQ(why, "z = 0.2 below the arena floor 0.3 (arena.min z 0 + margin 0.3)");
  // A short buffer is cut, not overrun.
  char tiny[8];
  EXPECT_FALSE(insideArena(a, Vec3(0, 0, -5), a.margin, tiny, sizeof tiny));
  EXPECT_STREQ(tiny, "z = -5 ");
}

TEST(Cli, BadScenarioExitsNonZeroAndWritesNothing) {
  const auto dir = std::filesystem::temp_directory_path() / "fleetmpc_cli_bad";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const auto file = dir / "bad.yaml";
  std::ofstream(file) << replaceOnce(square(), "stages: 10", "stages: 0");
  const auto out = dir / "out";
  const std::string cmd = std::string(FLEETMPC_CLI) + " run " + file.string() + " --out " +
                          out.string() + " --no-plots 2>" + (dir / "err.txt").string();
  const int rc = std::system(cmd.c_str());
  EXPECT_NE(rc, 0);
  const std::string err = readFile((dir / "err.txt").string());
  EXPECT_NE(err.find("bad.yaml"), std::string::npos) << err;
  EXPECT_NE(err.find("solver.stages"), std::string::npos) << err;
  EXPECT_FALSE(std::filesystem::exists(out)) << "output directory was created";
  const int rc_missing = std::system(
      (std::string(FLEETMPC_CLI) + " run /nonexistent.yaml --out " + out.string() + " 2>/dev/null")
          .c_str());
  EXPECT_NE(rc_missing, 0);
}

// Given the --kmax override of run and bench (the GMRES iterations per update at most), when it
// is out of range, then the command refuses it by name and writes nothing; when it is valid, then
// the updates use it (bench reports it, and no update runs more iterations).
TEST(Cli, KmaxOverrideIsCheckedAndApplied) {
  const auto dir = std::filesystem::temp_directory_path() / "fleetmpc_cli_kmax";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const auto out = dir / "out";
  const std::string square_path = kConfig + "/paper_square.yaml";
  const int rc =
      std::system((std::string(FLEETMPC_CLI) + " run " + square_path + " --kmax 0 --out " +
                   out.string() + " --no-plots 2>" + (dir / "err.txt").string())
                      .c_str());
  EXPECT_NE(rc, 0);
  const std::string err = readFile((dir / "err.txt").string());
  EXPECT_NE(err.find("--kmax"), std::string::npos) << err;
  EXPECT_FALSE(std::filesystem::exists(out)) << "output directory was created";

  const std::string json_path = (dir / "bench.json").string();
  ASSERT_EQ(std::system((std::string(FLEETMPC_CLI) + " bench " + kConfig +
                         "/paper_avoidance.yaml --kmax 3 --updates 30 --json > " + json_path +
                         " 2>/dev/null")
                            .c_str()),
            0);
  const std::string json = readFile(json_path);
  EXPECT_NE(json.find("\"kmax\":3,"), std::string::npos) << json;
  // The first updates fly to a target 4 m away: without the override they run up to all 10.
  const std::regex max_iterations(
      "\"gmres_iterations\":\\{\"median\":[0-9.]+,\"max\":([0-9.]+)\\}");
  std::smatch m;
  ASSERT_TRUE(std::regex_search(json, m, max_iterations)) << json;
  EXPECT_EQ(std::stod(m[1].str()), 3.0) << json;
}

}  // namespace
}  // namespace fleetmpc
