// Map scenarios: OctoMap obstacles (mapping/) in fleet runs (fleet/), wired by src/map_scenario.
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "fleet_test_access.hpp"
#include "fleetmpc/core/velocity_drone_model.hpp"
#include "fleetmpc/fleet/plan_check.hpp"
#include "fleetmpc/fleet/plant.hpp"
#include "fleetmpc/fleet/runner.hpp"
#include "fleetmpc/fleet/scenario.hpp"
#include "map_scenario.hpp"
#include "random_goals.hpp"

namespace fleetmpc {
namespace {

const std::string kConfig = FLEETMPC_CONFIG_DIR;

struct MapRun {
  Scenario scenario;
  ScenarioMap map;
  RunResult result;
};

MapRun runWithMap(const std::string& name) {
  const std::string path = kConfig + "/" + name + ".yaml";
  MapRun r{loadScenario(path), *loadScenarioMap(path), {}};
  RunOptions opt;
  restrictArenaToMap(r.map, &r.scenario);  // as `fleetmpc run` does
  addMapToRun(r.map, &opt);
  r.result = runScenario(r.scenario, opt);
  return r;
}

double probe(const DroneSummary& d, const std::string& key) {
  for (const auto& p : d.probes) {
    if (p.key == key) return p.value;
  }
  ADD_FAILURE() << "no probe " << key;
  return 0.0;
}

// Every map scenario: all drones reach their targets, keep the map keep-out distance at every
// 1 ms instant (distance field), and never enter an occupied voxel (raw octree).
void expectMapScenarioHolds(const MapRun& r) {
  const double keep_out = r.map.sigmoid.d;
  for (const DroneSummary& d : r.result.drones) {
    EXPECT_TRUE(d.arrived) << "drone " << d.id;
    EXPECT_GE(probe(d, "min_map_distance_m"), keep_out - 0.02) << "drone " << d.id;
    EXPECT_EQ(probe(d, "inside_occupied"), 0.0) << "drone " << d.id;
  }
  EXPECT_EQ(r.result.status_counts.count("non-finite"), 0u);
  if (r.result.keep_out_m) {
    EXPECT_GE(r.result.closest_pair->distance_m, *r.result.keep_out_m - 0.02);
  }
}

TEST(MapScenario, TwoThreadsEqualOneThreadWithTheMapTerm) {
  // Given factory_map (sixteen drones among shelves: the map term and the pair sigmoid batched
  // over stages, both linearised in the GMRES products), 200 updates with one and two threads
  const std::string path = kConfig + "/factory_map.yaml";
  const ScenarioMap map = *loadScenarioMap(path);
  RunResult runs[2];
  for (int threads : {1, 2}) {
    Scenario sc = loadScenario(path);
    sc.solver.threads = threads;
    RunOptions opt;
    opt.updates = 200;
    restrictArenaToMap(map, &sc);
    addMapToRun(map, &opt);
    runs[threads - 1] = runScenario(sc, opt);
  }
  // then the runs are the same to 1e-12 (the threads' stages of the map term are its stages)
  ASSERT_EQ(runs[0].rows.size(), runs[1].rows.size());
  ASSERT_GT(runs[0].rows.size(), 0u);
  double worst = 0.0;
  for (std::size_t k = 0; k < runs[0].rows.size(); ++k) {
    worst = std::max(worst, (runs[0].rows[k].u - runs[1].rows[k].u).cwiseAbs().maxCoeff());
    worst = std::max(worst, (runs[0].rows[k].state - runs[1].rows[k].state).cwiseAbs().maxCoeff());
  }
  EXPECT_LE(worst, 1e-12);
}

TEST(MapScenario, PaperPillarBehavesLikeThePointObstacle) {
  const MapRun r = runWithMap("paper_avoidance_map");
  expectMapScenarioHolds(r);
  // The initial solve reaches the optimum (it stalled at ||H_u|| 0.8 before the initialisation
  // fell back on minimising the cost), so the run starts on the solution.
  EXPECT_LE(r.result.init_residual, 1e-9);
  // The same task with the obstacle as a point carried as states (safe_avoidance.yaml, the same
  // sigmoid, 1 m from the axis = 0.9 m from the pillar's surface): the drone passes at the same
  // distance from the axis each time (the timing differs: the pillar is seen through the field
  // from the start, the point through the predicted obstacle states). Not necessarily on the same
  // side: the first approach is head-on (the target is 0.2 m off the axis, 4 m away), and which
  // way round it goes is decided by rounding (it flipped for the pillar when the build moved to
  // FMA contractions); both are the same avoidance mirrored.
  const RunResult point = runScenario(loadScenario(kConfig + "/safe_avoidance.yaml"));
  auto passes = [](const RunResult& run) {  // x where the path crosses y = 0
    std::vector<double> xs;
    for (std::size_t k = 1; k < run.rows.size(); ++k) {
      const double y0 = run.rows[k - 1].state[1], y1 = run.rows[k].state[1];
      if (y0 * y1 < 0.0) xs.push_back(run.rows[k].state[0]);
    }
    return xs;
  };
  const std::vector<double> a = passes(point), b = passes(r.result);
  ASSERT_EQ(a.size(), 3u);
  ASSERT_EQ(b.size(), a.size());
  for (std::size_t k = 0; k < a.size(); ++k) {
    EXPECT_NEAR(std::abs(a[k]), std::abs(b[k]), 0.15) << "pass " << k;
  }
  EXPECT_NEAR(probe(r.result.drones[0], "min_map_distance_m") + 0.1,
              *point.drones[0].min_obstacle_distance_m, 0.10);
}

TEST(MapScenario, FactoryAmongShelvesEveryDroneArrivesClearOfShelvesAndEachOther) {
  expectMapScenarioHolds(runWithMap("factory_map"));
}

TEST(MapScenario, Geb079CorridorRealMap) {
  expectMapScenarioHolds(runWithMap("map_geb079"));
}

TEST(MapScenario, PowerPlantRealMap) {
  expectMapScenarioHolds(runWithMap("map_power_plant"));
}

TEST(MapScenario, NoMapSectionIsNoMap) {
  EXPECT_FALSE(loadScenarioMap(kConfig + "/paper_square.yaml").has_value());
}

std::string writeTemp(const std::string& name, const std::string& text) {
  const auto dir = std::filesystem::temp_directory_path() / "fleetmpc_map_scenario_test";
  std::filesystem::create_directories(dir);
  const auto path = dir / name;
  std::ofstream(path) << text;
  return path.string();
}

void expectMapSectionError(const std::string& map_yaml, const std::vector<std::string>& needles) {
  const std::string path = writeTemp("bad.yaml", "name: t\nduration: 1\ndrones: []\n" + map_yaml);
  try {
    loadScenarioMap(path);
    FAIL() << "expected an error for " << map_yaml;
  } catch (const std::exception& e) {
    for (const std::string& n : needles) {
      EXPECT_NE(std::string(e.what()).find(n), std::string::npos) << e.what() << " lacks " << n;
    }
  }
}

TEST(MapScenario, BadMapSectionsNameTheKeyOrTheMapFile) {
  const std::string spec = kConfig + "/maps/paper_pillar.yaml";
  expectMapSectionError("map: {spec: " + spec + ", colour: red}\n",
                        {"bad.yaml", "map.colour", "unknown key"});
  expectMapSectionError("map: {unknown: free}\n", {"map.file", "exactly one"});
  expectMapSectionError("map: {spec: " + spec + ", file: x.bt}\n", {"map.file", "exactly one"});
  expectMapSectionError("map: {spec: " + spec + ", unknown: maybe}\n", {"map.unknown", "'maybe'"});
  expectMapSectionError("map: {spec: " + spec + ", volume: [0, 0, 0, 1, 1]}\n", {"map.volume"});
  expectMapSectionError("map: {spec: " + spec + ", sigmoid: {a: -1}}\n", {"map.sigmoid.a", "'-1'"});
  // A field shorter than the sigmoid's reach would switch the push off: refused, with the fix.
  expectMapSectionError(
      "map: {spec: " + spec + ", max_distance: 1.0, sigmoid: {a: 3, b: 30, d: 1}}\n",
      {"map.max_distance", "max_distance >="});
  // A missing map file: the map layer's error, naming the file.
  expectMapSectionError("map: {file: no_such_map.bt}\n", {"no_such_map.bt"});
}

TEST(MapScenario, CliRunWritesTheMapMetricsToSummaryJson) {
  const auto out = std::filesystem::temp_directory_path() / "fleetmpc_map_cli_run";
  std::filesystem::remove_all(out);
  const std::string cmd = std::string(FLEETMPC_CLI) + " run " + kConfig +
                          "/paper_avoidance_map.yaml --out " + out.string() +
                          " --no-plots --quiet > /dev/null 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  std::ifstream in(out / "summary.json");
  const std::string json((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(json.find("\"min_map_distance_m\""), std::string::npos);
  EXPECT_NE(json.find("\"inside_occupied\": 0"), std::string::npos);
}

// The arena of a run with a map is the scenario's arena intersected with the map's volume; a start
// or target outside that volume (by the margin) is an error naming the map's volume.
TEST(MapScenario, ArenaIsIntersectedWithTheMapVolume) {
  auto scenario = [](const std::string& volume, const std::string& arena) {
    return writeTemp("arena_map.yaml",
                     "name: t\nduration: 1\n" + arena + "map: {spec: " + kConfig +
                         "/maps/paper_pillar.yaml, unknown: free, max_distance: 3.5, sigmoid: {a: "
                         "3, b: 30, d: 0.9}, volume: " +
                         volume +
                         "}\ndrones: [{id: 0, initial_state: [0, -2, 1, 0, 0, 0], targets: [{t: "
                         "0, state: [0.2, 2, 1, 0, 0, 0]}]}]\n");
  };
  auto expectError = [](const std::string& path, const std::string& needle) {
    Scenario sc = loadScenario(path);  // the fleet layer alone knows no map: it loads
    try {
      restrictArenaToMap(*loadScenarioMap(path), &sc);
      FAIL() << "accepted " << needle;
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  expectError(scenario("[-1, -1.5, 0, 1, 3, 2.5]", ""),
              "drones[0].initial_state: y = -2 beyond map volume min y -1.2 (map volume min y "
              "-1.5 + margin 0.3)");
  expectError(scenario("[-1, -3, 0, 1, 1.5, 2.5]", ""),
              "drones[0].targets[0]: y = 2 beyond map volume max y 1.2 (map volume max y 1.5 - "
              "margin 0.3)");
  // The map's volume and the arena do not overlap in x.
  expectError(scenario("[2, -3, 0, 3, 3, 2.5]", "arena: {min: [-1, -5, 0], max: [1, 5, 3]}\n"),
              "arena.min[0]: must be below arena.max[0] (1), got 2 (the arena intersected with the "
              "map volume)");
  // Inside both: each face from the tighter of the two.
  const std::string ok = scenario("[-1, -3, 0.5, 1, 3, 2.5]", "arena: {max: [0.8, 10, 3]}\n");
  Scenario sc = loadScenario(ok);
  restrictArenaToMap(*loadScenarioMap(ok), &sc);
  EXPECT_EQ(sc.arena.min, Vec3(-1, -3, 0.5));
  EXPECT_EQ(sc.arena.max, Vec3(0.8, 3, 2.5));
  EXPECT_EQ(sc.arena.face_owner[0], "map volume");
  EXPECT_EQ(sc.arena.face_owner[3], "arena");
  EXPECT_EQ(sc.arena.face_owner[5], "map volume");
}

// A hall 10 x 6 x 3 m (unknown outside: occupied) with a wall across it from y = 0 to y = 4 at
// x = 5, a closed 2 x 2 m room in the corner beyond it, and a box. Keep-out 0.5 m.
std::string hallScenario(const std::string& name, const std::string& drones,
                         const std::string& extra_map = "", double duration = 30.0) {
  const std::string spec = writeTemp(name + "_spec.yaml",
                                     "resolution: 0.1\nbounds: {min: [0, 0, 0], max: [10, 6, 3]}\n"
                                     "shapes:\n"
                                     "  - {type: wall, from: [5, 0], to: [5, 4], thickness: 0.2}\n"
                                     "  - {type: wall, from: [8, 4], to: [10, 4], thickness: 0.2}\n"
                                     "  - {type: wall, from: [8, 4], to: [8, 6], thickness: 0.2}\n"
                                     "  - {type: box, min: [1.5, 1.5, 0], max: [2.5, 2.5, 2]}\n");
  return writeTemp(name + ".yaml",
                   "name: " + name + "\nduration: " + std::to_string(duration) +
                       "\nsolver: {horizon: 1.0, stages: 10, fd_step: 0.001, kmax: 10, zeta: 10.0, "
                       "sampling_period: 0.1}\npair_avoidance: {approach_distance: 1.5}\n"
                       "map: {spec: " +
                       spec +
                       ", unknown: occupied, max_distance: 3.0, sigmoid: {a: 20, b: 30, d: 0.5}" +
                       extra_map + "}\ndrones:\n" + drones);
}

std::string oneDrone(const std::string& start, const std::string& goal) {
  return "  - {id: 7, initial_state: [" + start + ", 0, 0, 0], targets: [{t: 0, state: [" + goal +
         ", 0, 0, 0]}]}\n";
}

struct CliResult {
  int code = 0;
  std::string out, err;
};

CliResult runCli(const std::string& args) {
  // One folder per process: ctest runs the tests of this file in parallel.
  const auto dir =
      std::filesystem::temp_directory_path() / ("fleetmpc_map_cli_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  const std::string out = (dir / "stdout").string(), err = (dir / "stderr").string();
  const std::string cmd = std::string(FLEETMPC_CLI) + " " + args + " > " + out + " 2> " + err;
  const int rc = std::system(cmd.c_str());
  auto slurp = [](const std::string& p) {
    std::ifstream in(p);
    return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  };
  return {WIFEXITED(rc) ? WEXITSTATUS(rc) : -1, slurp(out), slurp(err)};
}

void expectRefused(const std::string& scenario, const std::vector<std::string>& needles) {
  const auto out =
      std::filesystem::temp_directory_path() / ("fleetmpc_map_refused_" + std::to_string(getpid()));
  std::filesystem::remove_all(out);
  const CliResult r = runCli("run " + scenario + " --out " + out.string() + " --no-plots");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_EQ(r.out, "");  // before any output
  EXPECT_FALSE(std::filesystem::exists(out / "summary.json"));
  for (const std::string& n : needles)
    EXPECT_NE(r.err.find(n), std::string::npos) << r.err << " lacks " << n;
}

TEST(MapChecks, GoalInsideAWallIsRefusedBeforeAnyOutput) {
  expectRefused(hallScenario("goal_in_wall", oneDrone("2, 4.5, 1.5", "5, 2, 1.5")),
                {"drone 7: target 0 (t = 0 s) (5.000, 2.000, 1.500) is inside an occupied voxel",
                 "nearest free point (", "m away"});
}

TEST(MapChecks, StartInsideABoxIsRefused) {
  expectRefused(
      hallScenario("start_in_box", oneDrone("2, 2, 1", "3.5, 4.5, 1.5")),
      {"drone 7: start (2.000, 2.000, 1.000) is inside an occupied voxel", "nearest free point"});
}

TEST(MapChecks, GoalInsideTheKeepOutIsRefused) {
  expectRefused(hallScenario("goal_keep_out", oneDrone("2, 4.5, 1.5", "4.6, 2, 1.5")),
                {"drone 7: target 0", "(4.600, 2.000, 1.500) is inside the map keep-out"});
}

// A map keep-out an AR.Drone's frame (radius 0.26 m) would touch within, once the plan check's
// tolerance is taken off, is refused before any output; the same map with a Tello-size frame
// (radius 0.1 m) is accepted.
TEST(MapChecks, MapKeepOutTheFrameTouchesWithinIsRefused) {
  const std::string tight =
      hallScenario("frame_tight",
                   "  - {id: 7, initial_state: [2, 4.5, 1.5, 0, 0, 0], targets: [{t: 0, state: "
                   "[3.5, 4.5, 1.5, 0, 0, 0]}]}\n",
                   ", plan_check_tolerance: 0.3");
  expectRefused(tight, {"map.sigmoid.d: 0.5 m less plan_check_tolerance 0.3 m is less than drone "
                        "7's radius 0.26 m: its frame touches the map within the keep-out"});
  const std::string small =
      hallScenario("frame_small",
                   "  - {id: 7, radius: 0.1, initial_state: [2, 4.5, 1.5, 0, 0, 0], targets: "
                   "[{t: 0, state: [3.5, 4.5, 1.5, 0, 0, 0]}]}\n",
                   ", plan_check_tolerance: 0.3", 5.0);
  const CliResult r =
      runCli("run " + small + " --out /tmp/fleetmpc_map_frame_small --no-plots --force");
  EXPECT_EQ(r.err.find("radius"), std::string::npos) << r.err;
  EXPECT_NE(r.code, 2) << r.err;
}

// The pair part of the plan check brakes below pair_avoidance.d less the tolerance: two
// AR.Drone frames (0.26 m each) must not touch there either.
TEST(MapChecks, PairKeepOutTheFramesTouchWithinIsRefused) {
  const std::string two =
      "  - {id: 7, initial_state: [2, 4.5, 1.5, 0, 0, 0], targets: [{t: 0, state: [3.5, 4.5, "
      "1.5, 0, 0, 0]}]}\n"
      "  - {id: 8, initial_state: [3.5, 3.4, 1.5, 0, 0, 0], targets: [{t: 0, state: [2, 3.4, "
      "1.5, 0, 0, 0]}]}\n";
  const auto withPairD = [](const std::string& path, const std::string& d) {
    std::ifstream in(path);
    std::stringstream text;
    text << in.rdbuf();
    std::string yaml = text.str();
    const std::string key = "pair_avoidance: {approach_distance: 1.5}";
    yaml.replace(yaml.find(key), key.size(),
                 "pair_avoidance: {approach_distance: 1.5, d: " + d + "}");
    std::ofstream(path) << yaml;
    return path;
  };
  expectRefused(withPairD(hallScenario("pair_frames_tight", two), "0.53"),
                {"pair_avoidance.d: 0.53 m less map.plan_check_tolerance 0.02 m is less than "
                 "drones 7 and 8 (radius 0.26 + 0.26 = 0.52 m)"});
  const CliResult r =
      runCli("run " + withPairD(hallScenario("pair_frames_ok", two, "", 1.0), "0.54") +
             " --out /tmp/fleetmpc_map_pair_frames_ok --no-plots --force");
  EXPECT_EQ(r.err.find("pair_avoidance.d"), std::string::npos) << r.err;
  EXPECT_NE(r.code, 2) << r.err;
}

TEST(MapChecks, GoalInAClosedRoomIsRefused) {
  expectRefused(hallScenario("goal_in_room", oneDrone("2, 4.5, 1.5", "9, 5, 1.5")),
                {"(9.000, 5.000, 1.500) is not connected to the drone through free space",
                 "nearest free point"});
}

TEST(MapChecks, GoalOutsideTheFlightVolumeIsRefused) {
  // Outside the map (the arena check of the fleet layer would name the face; the map check runs
  // first where the point is inside the arena but the grid does not reach it).
  const CliResult r =
      runCli("run " + hallScenario("goal_outside", oneDrone("2, 4.5, 1.5", "2, 4.5, 2.9")) +
             " --out /tmp/fleetmpc_map_outside --no-plots --force");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_EQ(r.out, "");
  EXPECT_NE(r.err.find("z = 2.9"), std::string::npos) << r.err;
}

// The detour: behind the wall, reached round its free end, never inside it. The run
// prints the map metrics and exits 0.
TEST(MapChecks, DetourAroundAWallArrivesWithoutEnteringIt) {
  const auto out = std::filesystem::temp_directory_path() / "fleetmpc_map_detour";
  const CliResult r =
      runCli("run " + hallScenario("detour", oneDrone("3.5, 1.5, 1.5", "6.5, 1.5, 1.5")) +
             " --out " + out.string() + " --no-plots --quiet --force");
  EXPECT_EQ(r.code, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("drone 7: min map distance"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("inside occupied 0 ms, arrived"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("paths: 1 planned"), std::string::npos) << r.out;
}

TEST(MapChecks, RunThatDoesNotArriveExitsNonZeroUnlessAllowed) {
  // 3 s cannot cover the 8 m detour.
  const std::string sc = hallScenario("short", oneDrone("3.5, 1.5, 1.5", "6.5, 1.5, 1.5"), "", 3.0);
  const auto out = std::filesystem::temp_directory_path() / "fleetmpc_map_short";
  const CliResult r =
      runCli("run " + sc + " --out " + out.string() + " --no-plots --quiet --force");
  EXPECT_EQ(r.code, 3);
  EXPECT_NE(r.out.find("drone 7: min map distance"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("did not arrive, plan unsafe on 0 updates  FAILED"), std::string::npos)
      << r.out;
  const CliResult allowed =
      runCli("run " + sc + " --out " + out.string() + " --no-plots --quiet --force --allow-fail");
  EXPECT_EQ(allowed.code, 0);
  EXPECT_NE(allowed.err.find("--allow-fail: exit status 0 instead of 3"), std::string::npos)
      << allowed.err;
}

struct PlannedRun {
  MapRun run;
  std::shared_ptr<PlanningLog> log;
};

PlannedRun runPlanned(const std::string& path, const std::function<void(RunOptions*)>& edit = {}) {
  PlannedRun r{{loadScenario(path), *loadScenarioMap(path), {}}, nullptr};
  RunOptions opt;
  restrictArenaToMap(r.run.map, &r.run.scenario);
  buildPlanner(&r.run.map, r.run.scenario);
  checkScenarioPoints(r.run.map, r.run.scenario);
  addMapToRun(r.run.map, &opt);
  r.log = addPlanningToRun(r.run.map, r.run.scenario, &opt);
  if (edit) edit(&opt);
  r.run.result = runScenario(r.run.scenario, opt);
  return r;
}

// From update 20 on, the warm start's forward input of the first drone at every stage is set to
// `value` (a warm start can hold anything; the commands are clamped to the bounds).
std::function<void(int, FleetController&)> poisonForwardInput(double value) {
  return [value](int k, FleetController& c) {
    if (k < 20) return;
    Vec& u = FleetControllerTestAccess::plannedInputs(c);
    const int nu = c.problem().nu();  // the inputs of all drones per stage, the first drone first
    for (int i = 0; i < c.solver().stages(); ++i) u[i * nu] = value;
  };
}

// The plan check: from t = 2 s every update starts from a warm start poisoned to fly at full
// forward command into the wall 0.8 m ahead (psi = 0: +x). With the check the drone brakes to
// hover on those updates and never gets nearer than the keep-out; without it the same poison
// flies it into the wall.
TEST(MapChecks, PoisonedWarmStartIntoAWallBrakesInstead) {
  const std::string path = hallScenario("poison", oneDrone("4.1, 2, 1.5", "4.1, 2, 1.5"),
                                        ", planner: {enabled: false}", 6.0);
  // Twice the forward bound: a warm start can hold anything (the commands are clamped to 1).
  constexpr double kPoison = 2.0;
  auto run = [&](bool check) {
    return runPlanned(path,
                      [&](RunOptions* opt) {
                        if (!check) opt->plan_check = nullptr;
                        opt->before_update = poisonForwardInput(kPoison);
                      })
        .run.result;
  };
  const RunResult braked = run(true);
  EXPECT_GE(braked.drones[0].plan_unsafe_updates, 20);  // of the 40 poisoned updates
  EXPECT_EQ(probe(braked.drones[0], "inside_occupied"), 0.0);
  EXPECT_GE(probe(braked.drones[0], "min_map_distance_m"), 0.5 - 0.02);
  const RunResult flown = run(false);
  EXPECT_EQ(flown.drones[0].plan_unsafe_updates, 0);
  EXPECT_LT(probe(flown.drones[0], "min_map_distance_m"), 0.5 - 0.1);
}

// Fleets in maps (issue 18, item 5): as `fleetmpc run` does, every drone on its own global path
// and carrot, the plan check on. No deadlock (every drone arrives before the end), the pair
// keep-out and the map's held at every 1 ms instant (2 cm tolerance), never inside a voxel.
void expectFleetInMapHolds(const PlannedRun& r, double arrive_by) {
  expectMapScenarioHolds(r.run);
  ASSERT_TRUE(r.run.result.keep_out_m.has_value());
  for (const DroneSummary& d : r.run.result.drones) {
    ASSERT_TRUE(d.arrival_s.has_value()) << "drone " << d.id;
    EXPECT_LE(*d.arrival_s, arrive_by) << "drone " << d.id;
  }
  EXPECT_EQ(r.log->failures, 0);
}

TEST(MapFleet, Factory16RandomStationsAmongShelvesEveryDroneArrives) {
  const PlannedRun r = runPlanned(kConfig + "/map_factory16.yaml");
  ASSERT_EQ(r.run.result.drones.size(), 16u);
  expectFleetInMapHolds(r, 40.0);
  EXPECT_EQ(r.log->plan_seconds.size() - r.log->replans, 16u);  // one path per drone and target
}

TEST(MapFleet, Geb079EightDronesSwapEndsInTheRealCorridor) {
  const PlannedRun r = runPlanned(kConfig + "/map_geb079_swap8.yaml");
  ASSERT_EQ(r.run.result.drones.size(), 8u);
  expectFleetInMapHolds(r, 30.0);
}

// Through geb079's door (x = 2 m) and past its clutter (x = 6 m), four drones from each end
// (issue 18, item 5; the swap that stalled in the door before the pair plan check and the
// re-planning): no deadlock, every drone arrives, pair and map keep-outs held.
TEST(MapFleet, Geb079EightDronesSwapThroughTheDoor) {
  const PlannedRun r = runPlanned(kConfig + "/map_geb079_door8.yaml");
  ASSERT_EQ(r.run.result.drones.size(), 8u);
  expectFleetInMapHolds(r, 30.0);
}

// Re-planning round a parked drone (issue 18, item 3): a hall whose cross wall at x = 5 m has a
// window (2 m square, y 1.5 .. 3.5, z 0.5 .. 2.5) on the straight line and a full-height gap at
// its end (y 4.2 .. 6). Drone 2 holds in the middle of the window and flies none of its commands
// (it hovers where it is, as a drone that no longer follows the fleet: a cooperating one simply
// makes room, the MPC moves it aside); drone 1 is sent through the window. Its first path
// (planned on the map alone) runs through it; the pair keep-out 1 m and the map's 0.5 m leave no
// way past the parked drone there, so once drone 1 has stalled in front of it, it is planned
// again round it, through the gap, and arrives. The re-plans are counted and bounded (at most 4
// per target, one every 3 s: no flapping).
TEST(MapFleet, ParkedDroneOnThePathIsPlannedRound) {
  const std::string spec =
      writeTemp("window_spec.yaml",
                "resolution: 0.1\nbounds: {min: [0, 0, 0], max: [10, 6, 3]}\nshapes:\n"
                "  - {type: wall, from: [5, 0], to: [5, 1.5], thickness: 0.2}\n"
                "  - {type: box, min: [4.9, 1.5, 0], max: [5.1, 3.5, 0.5]}\n"
                "  - {type: box, min: [4.9, 1.5, 2.5], max: [5.1, 3.5, 3]}\n"
                "  - {type: wall, from: [5, 3.5], to: [5, 4.2], thickness: 0.2}\n");
  const std::string path =
      writeTemp("parked.yaml",
                "name: parked\nduration: 40\n"
                "solver: {horizon: 1.0, stages: 10, fd_step: 0.001, kmax: 10, zeta: 10.0, "
                "sampling_period: 0.1}\n"
                "pair_avoidance: {a: 3, b: 30, d: 1, lateral_bias: 2, approach_distance: 1.5}\n"
                "map: {spec: " +
                    spec +
                    ", unknown: occupied, max_distance: 3.0, sigmoid: {a: 20, b: 30, d: 0.5}}\n"
                    "drones:\n"
                    "  - {id: 1, initial_state: [2, 2.5, 1.5, 0, 0, 0], targets: [{t: 0, state: "
                    "[8, 2.5, 1.5, "
                    "0, 0, 0]}]}\n"
                    "  - {id: 2, initial_state: [5, 2.5, 1.5, 0, 0, 0], targets: [{t: 0, state: "
                    "[5, 2.5, 1.5, "
                    "0, 0, 0]}]}\n");
  const PlannedRun r = runPlanned(path, [](RunOptions* opt) {
    const auto check = opt->plan_check;
    opt->plan_check = [check](double t, const FleetController& c, const ControlOutput& out,
                              std::vector<char>* unsafe) {
      check(t, c, out, unsafe);
      (*unsafe)[1] = 1;  // drone 2 hovers in place, whatever its plan
    };
  });
  expectFleetInMapHolds(r, 40.0);
  EXPECT_GE(r.log->drone_replans, 1);
  EXPECT_LE(r.log->drone_replans, 4);
}

// The right of way through a passage that fits one drone at a time (issue 18): a wall across the
// hall at x = 5 m whose only opening is a 1.6 m square window (y 2.2 .. 3.8, z 0.7 .. 2.3);
// with the map keep-out 0.5 m and the pair keep-out 1 m two drones cannot pass in it. Drones 1
// and 2 are sent through it from either side and stall head-on in front of it; drone 2, the
// larger id, waits off drone 1's path until drone 1 is by, then follows. Both arrive, keep-outs
// held. (Measured on this build: with the rule 17.7 s, 21 / 19 unsafe plans; without it the two
// pushed each other for 25.6 s, 109 / 95 unsafe plans; in a 1.4 m window neither arrived.)
TEST(MapFleet, SingleFileDoorTheLargerIdGivesWay) {
  const std::string spec =
      writeTemp("door_spec.yaml",
                "resolution: 0.1\nbounds: {min: [0, 0, 0], max: [10, 6, 3]}\nshapes:\n"
                "  - {type: wall, from: [5, 0], to: [5, 2.2], thickness: 0.2}\n"
                "  - {type: wall, from: [5, 3.8], to: [5, 6], thickness: 0.2}\n"
                "  - {type: box, min: [4.9, 2.2, 0], max: [5.1, 3.8, 0.7]}\n"
                "  - {type: box, min: [4.9, 2.2, 2.3], max: [5.1, 3.8, 3]}\n");
  const std::string path = writeTemp(
      "door.yaml",
      "name: door\nduration: 40\n"
      "solver: {horizon: 1.0, stages: 10, fd_step: 0.001, kmax: 10, zeta: 10.0, "
      "sampling_period: 0.1}\n"
      "pair_avoidance: {a: 3, b: 30, d: 1, lateral_bias: 2, approach_distance: 1.5}\n"
      "map: {spec: " +
          spec +
          ", unknown: occupied, max_distance: 3.0, sigmoid: {a: 20, b: 30, d: 0.5}, planner: "
          "{margin: 0.05}}\n"
          "drones:\n"
          "  - {id: 1, initial_state: [2, 3, 1.5, 0, 0, 0], targets: [{t: 0, state: [8, 3, 1.5, 0, "
          "0, 0]}]}\n"
          "  - {id: 2, initial_state: [8, 3.2, 1.5, 0, 0, 0], targets: [{t: 0, state: [2, 3.2, "
          "1.5, "
          "0, 0, 0]}]}\n");
  const PlannedRun r = runPlanned(path);
  expectFleetInMapHolds(r, 40.0);
  EXPECT_GE(r.log->yields, 1);
  EXPECT_LE(r.log->yields, 4);
  // Drone 1 (the right of way) is through first.
  EXPECT_LT(*r.run.result.drones[0].arrival_s, *r.run.result.drones[1].arrival_s);
}

// The plan check covers the pairs: in the hall, drone 1 holds 1.6 m ahead (+x) of drone 7; from
// t = 2 s every update of the fleet starts from a warm start poisoned to fly drone 7 forward at
// twice the bound, into drone 1. With the check both brake on the updates whose predictions come
// nearer than the pair keep-out minus the tolerance, and the pair keeps its keep-out; without
// it the same poison flies drone 7 into drone 1's keep-out.
TEST(MapChecks, PoisonedWarmStartIntoAnotherDroneBrakesBoth) {
  const std::string path = hallScenario(
      "poison_pair",
      oneDrone("2, 4.5, 1.5", "2, 4.5, 1.5") +
          "  - {id: 1, initial_state: [3.6, 4.5, 1.5, 0, 0, 0], targets: [{t: 0, state: [3.6, 4.5, "
          "1.5, 0, 0, 0]}]}\n",
      ", planner: {enabled: false}", 6.0);
  auto run = [&](bool check) {
    return runPlanned(path,
                      [&](RunOptions* opt) {
                        if (!check) opt->plan_check = nullptr;
                        opt->before_update = poisonForwardInput(2.0);
                      })
        .run.result;
  };
  const RunResult braked = run(true);
  EXPECT_GE(braked.drones[0].plan_unsafe_updates, 1);
  EXPECT_GE(braked.drones[1].plan_unsafe_updates, 1);
  ASSERT_TRUE(braked.keep_out_m.has_value());
  const double keep_out = *braked.keep_out_m;
  EXPECT_GE(braked.closest_pair->distance_m, keep_out - 0.02);
  const RunResult flown = run(false);
  EXPECT_LT(flown.closest_pair->distance_m, keep_out - 0.1);
}

// `fleetmpc map goals --fleet`: one round of the factory's 16 drones to random goals, all
// arriving clear of the map and of each other; --plan-only is refused (the fleet flies).
TEST(MapFleet, CliRandomFleetRoundArrives) {
  const CliResult r =
      runCli("map goals " + kConfig + "/map_factory16.yaml --fleet --pairs 1 --seed 5");
  EXPECT_EQ(r.code, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("fleet: 16 of 16 drones arrived (100.0 %)"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("inside occupied 0 ms"), std::string::npos) << r.out;
  const CliResult bad =
      runCli("map goals " + kConfig + "/map_factory16.yaml --fleet --plan-only --pairs 1");
  EXPECT_NE(bad.code, 0);
  EXPECT_NE(bad.err.find("--fleet flies the scenario's starts"), std::string::npos) << bad.err;
}

// The short version of tools/random_goals.sh: seeded random start/goal pairs in two real maps and
// the factory, each flown by one drone on its global path. Every connected pair arrives, never
// inside an occupied voxel, at least the keep-out minus 2 cm from the map; an unconnected goal is
// refused with the check's message. (The full runs: docs/user-guide.md#random-goals.)
TEST(MapRandomGoals, ShortVersionEveryConnectedPairArrivesClear) {
  for (const char* name : {"map_geb079", "factory_map", "map_power_plant"}) {
    RandomGoalSettings s;
    s.pairs = 6;
    s.seed = 7;
    const RandomGoalReport r = runRandomGoals(kConfig + "/" + name + ".yaml", s);
    ASSERT_EQ(r.runs.size(), 6u);
    int flown = 0;
    for (const RandomGoalRun& g : r.runs) {
      if (g.refused) {
        EXPECT_NE(g.refusal.find("not connected"), std::string::npos) << name << ": " << g.refusal;
        continue;
      }
      ++flown;
      EXPECT_TRUE(g.arrived) << name << " pair " << g.start.transpose() << " -> "
                             << g.goal.transpose() << ", " << g.final_error_m << " m short";
      EXPECT_EQ(g.inside_occupied, 0) << name;
      EXPECT_GE(g.min_map_distance_m, r.keep_out - 0.02) << name;
    }
    EXPECT_GE(flown, 4) << name;
  }
}

// The plan check's braking path (PlanChecker::walkBraking) against a wall x = wall: the command
// held for one period, then the hover, walked with the slope bound. It refuses exactly when the
// braking predictor's full path (BrakingPredictor, the failsafe's) comes within `below`, and the
// simulated plant braking the same way (command for 0.1 s, then its own hover) stays where the
// walk said.
TEST(PlanCheck, BrakingPathAgreesWithThePredictorAndThePlant) {
  FailsafeSettings fs;
  const VelocityDroneModel model;
  PlanCheckSettings pc;
  pc.period = 0.1;
  pc.map_below = 0.28;
  pc.failsafe = fs;
  struct Wall {
    double x;
  } wall{0.0};
  StaticClearance clear;
  clear.field = &wall;
  clear.distance = [](const void* w, const Vec3& p) {
    return static_cast<const Wall*>(w)->x - p.x();
  };
  const PlanChecker check(pc, clear);
  // 1 m/s: the hover saturates at first (the step-by-step walk); 0.5 m/s: it decays freely (one
  // straight segment).
  for (double speed : {1.0, 0.5}) {
    SCOPED_TRACE(speed);
    Vec6 x0;
    x0 << 0, 0, 1, 0, speed, 0.2 * speed;
    const Vec4 u(speed, 0.3 * speed, 0.0, 0.0);
    const BrakingPredictor predictor(fs);
    std::array<Vec3, BrakingPredictor::kMaxSamples> path;
    const int n = predictor.path(model, x0, u, 0.1, predictor.sampleStep(0.1), path.data());
    double farthest = 0.0;
    for (int k = 0; k < n; ++k) farthest = std::max(farthest, path[k].x());
    // The plant: RK4 at 1 ms, the command for 0.1 s, then stepHover.
    SimulatedDrone plant(VelocityDroneParams{}, 0.0, 0.0, x0);
    double plant_farthest = 0.0;
    for (int k = 0; k < 3000; ++k) {
      if (k < 100) {
        plant.step(u, 0.001);
      } else {
        plant.stepHover(fs.hover_time_constant, 0.001);
      }
      plant_farthest = std::max(plant_farthest, plant.position().x());
    }
    EXPECT_GT(farthest, 0.4 * speed + 0.1);  // the stopping distance the predictions miss
    EXPECT_NEAR(plant_farthest, farthest, 0.01);
    for (double margin : {-0.01, 0.01}) {
      wall.x = farthest + pc.map_below + margin;
      double t = 0.0;
      Vec3 at = Vec3::Zero();
      const double d = check.walkBraking(model, x0, u, 0.1, pc.map_below, &t, &at);
      if (margin < 0.0) {
        EXPECT_LT(d, pc.map_below);  // refused, at the point it names
        EXPECT_NEAR(wall.x - at.x(), d, 1e-12);
        EXPECT_GT(t, 0.1);  // in the hover, after the held period
      } else {
        EXPECT_GE(d, pc.map_below);
        EXPECT_GE(wall.x - plant_farthest, pc.map_below - 0.01);
      }
    }
    // Far from the wall the slope bound clears the whole path.
    wall.x = 5.0;
    double t = 0.0;
    Vec3 at = Vec3::Zero();
    EXPECT_GE(check.walkBraking(model, x0, u, 0.1, pc.map_below, &t, &at), pc.map_below);
  }
}

// A straight segment between two predicted points that both clear a corner (a point obstacle)
// but passes it nearer than `below`: refused; a segment that clears it: accepted.
TEST(PlanCheck, SegmentBetweenClearPredictionsPastACornerIsRefused) {
  PlanCheckSettings pc;
  pc.map_below = 0.4;
  StaticClearance clear;
  clear.distance = [](const void*, const Vec3& p) { return p.norm(); };
  const PlanChecker check(pc, clear);
  const Vec3 a(-1.0, 0.3, 0.0), b(1.0, 0.3, 0.0);
  double worst = 0.0;
  Vec3 at = Vec3::Zero();
  ASSERT_GT(a.norm(), 1.0);
  EXPECT_FALSE(check.segmentClear(a, a.norm(), b, b.norm(), 0.4, &worst, &at));
  EXPECT_LT(worst, 0.4);
  EXPECT_NEAR(at.norm(), worst, 1e-12);
  EXPECT_TRUE(check.segmentClear(a, a.norm(), b, b.norm(), 0.28, &worst, &at));
}

// Issue 18's factory fleet, round 2 of `fleetmpc map goals --fleet --seed 1`: drones 5 and 14
// left a mutual stall flying at each other and swapping altitudes (clamped commands the stage
// predictions did not show), 0.410 m apart at t = 6.26 s against the pair keep-out of 0.5 m. The
// braking paths of the commands flown are now checked pairwise: every round holds the keep-out
// minus 2 cm, to the map and between drones, and every drone arrives.
TEST(MapFleet, RandomFleetRoundsHoldThePairKeepOut) {
  RandomGoalSettings s;
  s.pairs = 3;
  s.seed = 1;
  const RandomFleetReport r = runRandomFleet(kConfig + "/map_factory16.yaml", s);
  ASSERT_EQ(r.rounds.size(), 3u);
  for (std::size_t k = 0; k < r.rounds.size(); ++k) {
    const RandomFleetRound& g = r.rounds[k];
    EXPECT_EQ(g.arrived, g.drones) << "round " << k;
    EXPECT_EQ(g.inside_occupied, 0) << "round " << k;
    EXPECT_GE(g.min_map_distance_m, r.keep_out - 0.02) << "round " << k;
    EXPECT_GE(g.min_separation_m, r.pair_keep_out - 0.02) << "round " << k;
  }
}

}  // namespace
}  // namespace fleetmpc
