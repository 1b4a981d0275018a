// The fleetmpc command line as a user meets it (issue 16, CLI hygiene): exit codes of usage
// errors, the --out folder and --force, plots drawn without a shell, the per-drone table, the
// fleet target spacing warning; and every shipped configuration loading with what it needs.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "fleetmpc/fleet/scenario.hpp"
#include "fleetmpc/mapping/map_spec.hpp"
#include "map_scenario.hpp"
#include "run_output_dir.hpp"

namespace fleetmpc {
namespace {

namespace fs = std::filesystem;
const std::string kConfig = FLEETMPC_CONFIG_DIR;
const std::string kSource = FLEETMPC_SOURCE_DIR;

std::string readFile(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

/// The folders the tests made: removed at the end when every test passed (kept to look at else).
std::vector<fs::path>& madeDirs() {
  static std::vector<fs::path> dirs;
  return dirs;
}
class RemoveMadeDirs : public ::testing::Environment {
 public:
  void TearDown() override {
    if (!::testing::UnitTest::GetInstance()->Passed()) return;
    std::error_code ec;
    for (const fs::path& d : madeDirs()) fs::remove_all(d, ec);
  }
};
const auto* const kCleanup = ::testing::AddGlobalTestEnvironment(new RemoveMadeDirs);

struct CliResult {
  int status = -1;  ///< exit status; 128 + signal
  std::string out, err;
};

/// Runs the fleetmpc CLI with exactly these arguments (no shell), `env` ("NAME=value") added.
CliResult cli(const std::vector<std::string>& args, const std::vector<std::string>& env = {}) {
  static int serial = 0;
  const fs::path dir = fs::temp_directory_path() / ("fleetmpc_cli_io_" + std::to_string(getpid()));
  if (serial == 0) madeDirs().push_back(dir);
  fs::create_directories(dir);
  const fs::path out = dir / (std::to_string(++serial) + ".out");
  const fs::path err = dir / (std::to_string(serial) + ".err");
  const pid_t pid = fork();
  if (pid == 0) {
    const int o = ::open(out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int e = ::open(err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    dup2(o, 1);
    dup2(e, 2);
    for (const std::string& kv : env) putenv(const_cast<char*>(kv.c_str()));
    std::vector<char*> argv{const_cast<char*>(FLEETMPC_CLI)};
    for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    execv(argv[0], argv.data());
    _exit(127);
  }
  int st = 0;
  waitpid(pid, &st, 0);
  CliResult r;
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
  r.out = readFile(out);
  r.err = readFile(err);
  return r;
}

fs::path freshDir(const std::string& name) {
  const fs::path d =
      fs::temp_directory_path() / ("fleetmpc_cli_" + name + "_" + std::to_string(getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  madeDirs().push_back(d);
  return d;
}

std::set<std::string> entries(const fs::path& dir) {
  std::set<std::string> s;
  for (const auto& e : fs::directory_iterator(dir)) s.insert(e.path().filename().string());
  return s;
}

bool hasDds() {
  static const bool dds = cli({"--help"}).out.find("record") != std::string::npos;
  return dds;
}

// Given wrong command lines of every subcommand (a missing argument, an unknown option, a value of
// the wrong type or range, no or an unknown subcommand), when fleetmpc parses them, then it exits
// 2 (as documented; CLI11's own codes are 105, 106, 109, ...) with a message on stderr, while
// --help and --version exit 0.
TEST(Cli, UsageErrorsExitTwoAndHelpZero) {
  const std::string square = kConfig + "/paper_square.yaml";
  const std::string out = (fs::temp_directory_path() / "fleetmpc_cli_usage_out").string();
  std::vector<std::vector<std::string>> wrong = {
      {},
      {"fly"},
      {"run"},
      {"run", square},
      {"run", square, "--out", out, "--kmax", "many"},
      {"run", square, "--out", out, "--kmax", "0"},
      {"run", square, "--out", out, "--colour", "red"},
      {"bench", "--drones", "0"},
      {"bench", "--drones", "2", "--kmax", "6,0"},
      {"bench", "--drones", "2", "--kmax", "6,ten"},
      {"bench", "--updates", "-3"},
      {"map"},
      {"map", "info"},
      {"map", "info", "x.bt", "--unknown", "maybe"},
      {"map", "make", "spec.yaml"},
  };
  if (hasDds()) {
    wrong.push_back({"record"});
    wrong.push_back({"target", "--drone", "one", "--pos", "0,0,1"});
    wrong.push_back({"serve", "--no-such-flag"});
    wrong.push_back({"bridge"});
    wrong.push_back({"bridge", "ardrone", "--drone", "0"});
    wrong.push_back({"bridge", "tello", "--drone", "0", "--ip", "300.1.1.1"});
    wrong.push_back({"mocap", "--body", "1=a"});
  }
  for (const auto& args : wrong) {
    std::string line;
    for (const std::string& a : args) line += " " + a;
    SCOPED_TRACE("fleetmpc" + line);
    const CliResult r = cli(args);
    EXPECT_EQ(r.status, 2) << r.err;
    EXPECT_FALSE(r.err.empty());
  }
  EXPECT_FALSE(fs::exists(out)) << "a usage error wrote the --out folder";
  for (const auto& args : std::vector<std::vector<std::string>>{
           {"--help"}, {"run", "--help"}, {"map", "info", "--help"}, {"--version"}}) {
    const CliResult r = cli(args);
    EXPECT_EQ(r.status, 0) << args[0] << r.err;
    EXPECT_FALSE(r.out.empty());
  }
  const CliResult help = cli({"run", "--help"});
  EXPECT_NE(help.out.find("--force"), std::string::npos) << help.out;
}

// Given a folder with something in it, when `run --out` names it without --force, then the run
// is refused before it starts (exit 2, the message naming the folder, what is in it and --force)
// and nothing in the folder changes; given --force, then only the files a run writes are replaced
// (the user's file stays) and no stale CSV or plot of the earlier run (an obstacle scenario's
// obstacles.csv and xy_path.png) is left beside the new run's outputs.
TEST(Cli, OutFolderIsRefusedUnlessForceWhichReplacesOnlyARunsFiles) {
  const fs::path dir = freshDir("force");
  std::ofstream(dir / "notes.txt") << "mine\n";
  const CliResult refused =
      cli({"run", kConfig + "/paper_avoidance.yaml", "--out", dir.string(), "--quiet"});
  EXPECT_EQ(refused.status, 2) << refused.err;
  EXPECT_NE(
      refused.err.find("run --out '" + dir.string() + "': the folder is not empty (notes.txt)"),
      std::string::npos)
      << refused.err;
  EXPECT_NE(refused.err.find("--force"), std::string::npos) << refused.err;
  EXPECT_EQ(entries(dir), std::set<std::string>{"notes.txt"});

  // An obstacle scenario first (obstacles.csv, xy_path.png), with plots.
  ASSERT_EQ(
      cli({"run", kConfig + "/paper_avoidance.yaml", "--out", dir.string(), "--quiet", "--force"})
          .status,
      0);
  const std::set<std::string> first = entries(dir);
  for (const char* f : {"notes.txt", "trajectory.csv", "summary.json", "obstacles.csv",
                        "trajectory.png", "xy_path.png"}) {
    EXPECT_TRUE(first.count(f)) << f;
  }
  // Then the square (no obstacles) into the same folder: refused, then forced.
  const std::string before = readFile(dir / "summary.json");
  EXPECT_EQ(cli({"run", kConfig + "/paper_square.yaml", "--out", dir.string(), "--quiet"}).status,
            2);
  EXPECT_EQ(readFile(dir / "summary.json"), before);
  const CliResult forced =
      cli({"run", kConfig + "/paper_square.yaml", "--out", dir.string(), "--quiet", "--force"});
  ASSERT_EQ(forced.status, 0) << forced.err;
  EXPECT_EQ(entries(dir), (std::set<std::string>{"notes.txt", "trajectory.csv", "summary.json",
                                                 "trajectory.png"}));
  EXPECT_EQ(readFile(dir / "notes.txt"), "mine\n");
  EXPECT_NE(readFile(dir / "summary.json").find("\"scenario\": \"paper_square\""),
            std::string::npos);

  // --force keeps a folder of the user's that happens to bear an output's name, and says so.
  fs::create_directories(dir / "separation.csv");
  const CliResult folder = cli({"run", kConfig + "/paper_square.yaml", "--out", dir.string(),
                                "--quiet", "--force", "--no-plots"});
  EXPECT_EQ(folder.status, 2);
  EXPECT_NE(folder.err.find("separation.csv is a folder"), std::string::npos) << folder.err;
  // --out naming a file: refused by name.
  const CliResult file = cli({"run", kConfig + "/paper_square.yaml", "--out",
                              (dir / "notes.txt").string(), "--quiet", "--force"});
  EXPECT_EQ(file.status, 2);
  EXPECT_NE(file.err.find("exists and is not a folder"), std::string::npos) << file.err;
}

// Given runs of each kind of output (obstacles, a map, a fleet) with plots, then every file they
// write is one that --force replaces (runOutputFiles), so none can outlive a later run.
TEST(Cli, EveryFileARunWritesIsOneForceReplaces) {
  const std::vector<std::string>& known = runOutputFiles();
  for (const char* scenario : {"paper_avoidance", "paper_avoidance_map", "arena_swap4"}) {
    SCOPED_TRACE(scenario);
    const fs::path dir = freshDir(std::string("files_") + scenario);
    const CliResult r = cli(
        {"run", kConfig + "/" + scenario + ".yaml", "--out", dir.string(), "--quiet", "--force"});
    ASSERT_EQ(r.status, 0) << r.err;
    const std::set<std::string> written = entries(dir);
    EXPECT_GE(written.size(), 4u);
    for (const std::string& f : written) {
      EXPECT_NE(std::find(known.begin(), known.end(), f), known.end()) << f;
    }
  }
}

// Given `fleetmpc record` with a non-empty --out folder, then it is refused like `run` (exit 2),
// before any DDS entity is made.
TEST(Cli, RecordRefusesANonEmptyOutFolder) {
  if (!hasDds()) GTEST_SKIP() << "built without DDS: no record command";
  const fs::path dir = freshDir("record");
  std::ofstream(dir / "trajectory.csv") << "old\n";
  const CliResult r = cli({"record", "--domain", "200", "--out", dir.string(), "--duration", "1"});
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_NE(r.err.find("record --out '" + dir.string() + "': the folder is not empty"),
            std::string::npos)
      << r.err;
  EXPECT_EQ(readFile(dir / "trajectory.csv"), "old\n");
}

// Given an --out folder whose name has a quote and spaces, then the plots are drawn into it (the
// script gets its arguments as an argv, no shell); given no Python interpreter or a Python without
// matplotlib, then the run still exits 0 and a warning names what is missing.
TEST(Cli, PlotsAreDrawnWithoutAShellAndTheirFailureNamesWhatIsMissing) {
  const fs::path dir = freshDir("plots") / "it's here";
  const CliResult ok =
      cli({"run", kConfig + "/paper_square.yaml", "--out", dir.string(), "--quiet"});
  ASSERT_EQ(ok.status, 0) << ok.err;
  EXPECT_TRUE(fs::exists(dir / "trajectory.png")) << ok.out << ok.err;
  EXPECT_NE(ok.out.find("wrote plots to " + dir.string()), std::string::npos) << ok.out;

  const fs::path none = dir.parent_path() / "no python";
  const CliResult no_python =
      cli({"run", kConfig + "/paper_square.yaml", "--out", none.string(), "--quiet"},
          {"FLEETMPC_PYTHON=/nonexistent/python3"});
  EXPECT_EQ(no_python.status, 0) << no_python.err;
  EXPECT_NE(no_python.err.find("warning: plots skipped: cannot run the Python interpreter "
                               "'/nonexistent/python3'"),
            std::string::npos)
      << no_python.err;
  EXPECT_TRUE(fs::exists(none / "trajectory.csv"));
  EXPECT_FALSE(fs::exists(none / "trajectory.png"));

  // A matplotlib that cannot be imported (shadowed on PYTHONPATH), as on a Python without it.
  const fs::path fake = dir.parent_path() / "fake" / "matplotlib";
  fs::create_directories(fake);
  std::ofstream(fake / "__init__.py") << "raise ImportError('No module named matplotlib')\n";
  const fs::path no_mpl = dir.parent_path() / "no matplotlib";
  const CliResult no_matplotlib =
      cli({"run", kConfig + "/paper_square.yaml", "--out", no_mpl.string(), "--quiet"},
          {"PYTHONPATH=" + fake.parent_path().string()});
  EXPECT_EQ(no_matplotlib.status, 0) << no_matplotlib.err;
  EXPECT_NE(no_matplotlib.err.find("warning: plots skipped: matplotlib is missing"),
            std::string::npos)
      << no_matplotlib.err;
  EXPECT_NE(no_matplotlib.err.find("python3-matplotlib"), std::string::npos);
  EXPECT_FALSE(fs::exists(no_mpl / "trajectory.png"));
  // Any other failure of the script: its exit status, named with the command.
  const fs::path failing = dir.parent_path() / "failing";
  const CliResult failed =
      cli({"run", kConfig + "/paper_square.yaml", "--out", failing.string(), "--quiet"},
          {"FLEETMPC_PYTHON=/bin/false"});
  EXPECT_EQ(failed.status, 0) << failed.err;
  EXPECT_NE(failed.err.find("warning: plots skipped: /bin/false "), std::string::npos)
      << failed.err;
  EXPECT_NE(failed.err.find("plot_run.py failed with exit status 1"), std::string::npos)
      << failed.err;
  EXPECT_EQ(failed.out.find("wrote plots"), std::string::npos) << failed.out;
}

struct TableRow {
  int id;
  std::string arrived;
  std::string rest;
};

/// The per-drone rows of `run`'s table: "  ID  yes|NO  ...".
std::map<int, TableRow> droneRows(const std::string& out) {
  std::map<int, TableRow> rows;
  const std::regex row(R"(^ +(\d+) +(yes|NO) +(.*)$)");
  std::istringstream in(out);
  std::string line;
  while (std::getline(in, line)) {
    std::smatch m;
    if (std::regex_match(line, m, row)) rows[std::stoi(m[1])] = {std::stoi(m[1]), m[2], m[3]};
  }
  return rows;
}

// Given a fleet of more than four drones (which printed no per-drone rows before), then `run`
// prints one row per drone with its arrival and its closest approach to another drone (the same
// as summary.json's), each row short enough to read in a terminal.
TEST(Cli, OneRowPerDroneForAnyFleetSize) {
  const fs::path dir = freshDir("table");
  const CliResult r =
      cli({"run", kConfig + "/arena_circle8.yaml", "--out", dir.string(), "--quiet", "--no-plots"});
  ASSERT_EQ(r.status, 0) << r.err;
  const auto rows = droneRows(r.out);
  ASSERT_EQ(rows.size(), 8u) << r.out;
  const auto summary = nlohmann::json::parse(readFile(dir / "summary.json"));
  for (const auto& d : summary["drones"]) {
    const int id = d["id"];
    SCOPED_TRACE(id);
    ASSERT_TRUE(rows.count(id));
    EXPECT_EQ(rows.at(id).arrived, d["arrived"].get<bool>() ? "yes" : "NO");
    char sep[64];
    std::snprintf(sep, sizeof sep, "%.3f m (%d)", d["min_separation_m"].get<double>(),
                  d["nearest_drone"].get<int>());
    EXPECT_NE(rows.at(id).rest.find(sep), std::string::npos) << rows.at(id).rest;
  }
  // The fleet's closest pair is the smallest of the drones' closest approaches.
  double smallest = 1e9;
  for (const auto& d : summary["drones"])
    smallest = std::min(smallest, d["min_separation_m"].get<double>());
  EXPECT_DOUBLE_EQ(smallest, summary["min_separation_m"].get<double>());
  // A row fits a terminal: id, arrival, errors, separation, |u| and bounds in under 100 columns.
  std::istringstream in(r.out);
  std::string line;
  while (std::getline(in, line)) {
    if (std::regex_search(line, std::regex("^ +[0-9]+ +(yes|NO) "))) {
      EXPECT_LE(line.size(), 100u) << line;
    }
  }
  // Up to four drones the phase tables follow; here they are left to summary.json.
  EXPECT_NE(r.out.find("summary.json, drones[].phases"), std::string::npos);
  // A single drone: its row and its phase table.
  const CliResult one = cli({"run", kConfig + "/paper_square.yaml", "--out", (dir / "one").string(),
                             "--quiet", "--no-plots"});
  ASSERT_EQ(one.status, 0);
  EXPECT_EQ(droneRows(one.out).size(), 1u) << one.out;
  EXPECT_NE(one.out.find("drone 0 phases:"), std::string::npos) << one.out;
}

std::string replaceAll(std::string s, const std::string& from, const std::string& to) {
  for (std::size_t p = s.find(from); p != std::string::npos; p = s.find(from, p + to.size()))
    s.replace(p, from.size(), to);
  return s;
}

// Given the user guide's six-drone formation (config/examples/hall6.yaml, targets 2.5 d apart)
// with its targets moved 1.5 m (1.5 d) apart, when it is run, then the spacing warning is on
// stderr and in summary.json, the drones stop short of their targets, and the run exits 3 (it
// failed its purpose); the shipped formation gets no spacing warning and exits 0.
TEST(Cli, CloseFleetTargetsWarnAndARunThatDoesNotArriveExitsThree) {
  const fs::path dir = freshDir("spacing");
  std::string hall = readFile(kConfig + "/examples/hall6.yaml");
  hall = replaceAll(hall, "spec: hall_pillars.yaml",
                    "spec: " + kConfig + "/examples/hall_pillars.yaml");
  // The formation's second phase (back to the starts) is left out: the close targets are final.
  hall = std::regex_replace(hall, std::regex("\n +- \\{t: 20,[^\n]*"), "");
  hall = replaceAll(hall, "duration: 40", "duration: 25");
  for (const auto& [from, to] :
       std::vector<std::pair<std::string, std::string>>{{"[1.25, -2.5,", "[2, -1.5,"},
                                                        {"[1.25, 0,", "[2, 0,"},
                                                        {"[1.25, 2.5,", "[2, 1.5,"},
                                                        {"[3.75, -2.5,", "[3.5, -1.5,"},
                                                        {"[3.75, 0,", "[3.5, 0,"},
                                                        {"[3.75, 2.5,", "[3.5, 1.5,"}}) {
    ASSERT_NE(hall.find(from), std::string::npos) << from;
    hall = replaceAll(hall, from, to);
  }
  std::ofstream(dir / "close.yaml") << hall;
  const CliResult close = cli({"run", (dir / "close.yaml").string(), "--out",
                               (dir / "close").string(), "--quiet", "--no-plots"});
  EXPECT_EQ(close.status, 3) << close.err;
  EXPECT_NE(close.err.find("fleetmpc: warning: " + (dir / "close.yaml").string() +
                           ": drones 1 and 2 have targets 1.500 m apart from t = 0 s"),
            std::string::npos)
      << close.err;
  EXPECT_NE(close.err.find("closer than the 1.928 m at which parked drones still arrive "
                           "(pair_avoidance a = 3, b = 30, d = 1 m): they will likely stop short; "
                           "park drones 2.5 d = 2.5 m apart"),
            std::string::npos)
      << close.err;
  EXPECT_NE(close.err.find("did not arrive"), std::string::npos) << close.err;
  const auto summary = nlohmann::json::parse(readFile(dir / "close" / "summary.json"));
  int spacing_warnings = 0, arrived = 0;
  for (const auto& w : summary["warnings"])
    spacing_warnings += w.get<std::string>().find("still arrive") != std::string::npos;
  for (const auto& d : summary["drones"]) arrived += d["arrived"].get<bool>();
  // Seven pairs are 1.5 m apart (the diagonals, 2.12 m, can park): five named, two counted.
  EXPECT_EQ(spacing_warnings, 5) << summary["warnings"].dump(2);
  EXPECT_NE(summary["warnings"].back().get<std::string>().find("2 more pairs"), std::string::npos)
      << summary["warnings"].dump(2);
  EXPECT_EQ(arrived, 0);  // as measured in docs/user-guide.md (0 of 6)
  EXPECT_EQ(droneRows(close.out).size(), 6u) << close.out;

  const CliResult shipped = cli({"run", kConfig + "/examples/hall6.yaml", "--out",
                                 (dir / "shipped").string(), "--quiet", "--no-plots"});
  EXPECT_EQ(shipped.status, 0) << shipped.err;
  EXPECT_EQ(shipped.err.find("still arrive"), std::string::npos) << shipped.err;
}

// The spacing of the warning: where one neighbour's push, the slope of the pair sigmoid (a
// hand-written derivative, checked against central differences of the sigmoid itself), meets the
// tracking pull 2 q e at e = 5 cm; beyond it the push stays below the pull. Weaker weights need
// more room; no weight, no spacing holds.
TEST(SpacingRule, HoldingSpacingIsWhereTheSigmoidsPushMeetsTheTrackingPull) {
  const SigmoidParams fleet{3.0, 30.0, 1.0};
  const double r = holdingSpacing(fleet, 1.0);
  EXPECT_NEAR(r, 1.928, 0.001);
  auto cost = [&](double x) { return fleet.b / (1.0 + std::exp(-fleet.a * (1.0 - x * x))); };
  auto push = [&](double x) {
    const double h = 1e-6;
    return -(cost(x + h) - cost(x - h)) / (2 * h);
  };
  EXPECT_NEAR(push(r), 2.0 * 1.0 * 0.05, 0.002);
  EXPECT_GT(push(r - 0.01), 0.1);
  for (double x = r; x < 5.0; x += 0.01) EXPECT_LT(push(x), 0.1) << x;
  EXPECT_GT(holdingSpacing(fleet, 0.1), r);
  EXPECT_LT(holdingSpacing(fleet, 10.0), r);
  EXPECT_TRUE(std::isinf(holdingSpacing(fleet, 0.0)));
  // Scales with d: the same sigmoid shape at d = 2 (a / 4 keeps a d^2) needs twice the room.
  EXPECT_NEAR(holdingSpacing({0.75, 30.0, 2.0}, 0.5), 2 * r, 0.01);
}

std::vector<fs::path> yamlFilesUnder(const fs::path& root) {
  std::vector<fs::path> files;
  for (const auto& e : fs::recursive_directory_iterator(root)) {
    if (e.is_regular_file() && e.path().extension() == ".yaml") files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  return files;
}

// Given every YAML file under config/ (subfolders too), then each loads as what it is, with what
// it refers to: a scenario with its map (the map file or spec must be in the repository, and the
// arena cut to the map's volume must hold its starts and targets, as `run` checks), a map spec
// made into its octree; missions are the service tests' (Mission.EveryShippedMissionLoads).
TEST(ShippedConfigs, EveryScenarioWithItsMapAndEveryMapSpecLoads) {
  int scenarios = 0, with_map = 0, specs = 0, missions = 0, total = 0;
  for (const fs::path& p : yamlFilesUnder(kConfig)) {
    SCOPED_TRACE(p.string());
    ++total;
    const std::string rel = fs::relative(p, kConfig).string();
    if (rel.rfind("missions/", 0) == 0) {
      ++missions;
      continue;
    }
    const std::string text = readFile(p);
    if (std::regex_search(text, std::regex("(^|\n)shapes:"))) {
      EXPECT_NO_THROW(makeMap(loadMapSpec(p.string()), p.string()));
      ++specs;
      continue;
    }
    try {
      Scenario sc = loadScenario(p.string());
      if (const auto map = loadScenarioMap(p.string())) {
        restrictArenaToMap(*map, &sc);
        ++with_map;
      }
      ++scenarios;
    } catch (const std::exception& e) {
      ADD_FAILURE() << e.what();
    }
  }
  EXPECT_EQ(scenarios + specs + missions, total);
  EXPECT_GE(scenarios, 20);
  EXPECT_GE(with_map, 5);
  EXPECT_GE(specs, 3);
  EXPECT_GE(missions, 5);
}

// Given docs/examples/map_fr078.yaml (its map has no stated licence, so it is not shipped), then
// without the map it fails at load with an error naming the scenario, map.file and the missing
// file; everything else in it is valid.
TEST(ShippedConfigs, Fr078ExampleNamesTheMapItNeeds) {
  const std::string path = kSource + "/docs/examples/map_fr078.yaml";
  EXPECT_NO_THROW(loadScenario(path));
  const fs::path map = fs::path(path).parent_path() / "fr_078_tidyup.bt";
  if (fs::exists(map)) GTEST_SKIP() << map << " was downloaded: the example loads it";
  try {
    loadScenarioMap(path);
    FAIL() << "loaded without its map";
  } catch (const ConfigError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("map_fr078.yaml: map.file: the map '"), std::string::npos) << what;
    EXPECT_NE(what.find("fr_078_tidyup.bt' does not exist"), std::string::npos) << what;
  }
  const CliResult r =
      cli({"run", path, "--out", (fs::temp_directory_path() / "fleetmpc_cli_fr078").string()});
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("fr_078_tidyup.bt' does not exist"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace fleetmpc
