#include "run_output_dir.hpp"

#include <algorithm>
#include <filesystem>
#include <system_error>

#include "commands.hpp"

namespace fleetmpc {

namespace fs = std::filesystem;

const std::vector<std::string>& runOutputFiles() {
  // Keep in step with writeRunOutputs (fleet/src/runner.cpp), writeMapSlice (map_scenario.cpp)
  // and tools/plot_run.py; test Cli.OutFolder* fails on a file a run writes that is not here.
  static const std::vector<std::string> files = [] {
    std::vector<std::string> f;
    for (const char* csv :
         {"trajectory.csv", "summary.json", "obstacles.csv", "separation.csv", "map_slice.csv"}) {
      f.emplace_back(csv);
      f.push_back(std::string(csv) + ".partial");
    }
    for (const char* png : {"trajectory.png", "xy_path.png", "xy_paths.png", "separation.png"})
      f.emplace_back(png);
    return f;
  }();
  return files;
}

void prepareOutputDir(const std::string& dir, bool force, const std::string& command) {
  const std::string what = command + " --out '" + dir + "'";
  if (dir.empty()) throw InputError(command + " --out: the folder name is empty");
  std::error_code ec;
  const fs::file_status st = fs::status(dir, ec);
  if (st.type() == fs::file_type::not_found) {
    fs::create_directories(dir, ec);
    if (ec) throw InputError(what + ": cannot create the folder (" + ec.message() + ")");
    return;
  }
  if (ec) throw InputError(what + ": " + ec.message());
  if (!fs::is_directory(st)) throw InputError(what + ": exists and is not a folder");

  std::vector<std::string> entries;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec))
    entries.push_back(it->path().filename().string());
  if (ec) throw InputError(what + ": cannot list the folder (" + ec.message() + ")");
  if (entries.empty()) return;
  if (!force) {
    std::sort(entries.begin(), entries.end());
    std::string listed;
    for (std::size_t i = 0; i < entries.size() && i < 3; ++i)
      listed += (i ? ", " : "") + entries[i];
    if (entries.size() > 3) listed += " and " + std::to_string(entries.size() - 3) + " more";
    throw InputError(what + ": the folder is not empty (" + listed +
                     "); give a new or empty folder, or --force to replace the files a run "
                     "writes there (nothing else in it is touched)");
  }
  for (const std::string& name : runOutputFiles()) {
    const fs::path p = fs::path(dir) / name;
    const fs::file_status s = fs::symlink_status(p, ec);
    if (s.type() == fs::file_type::not_found) continue;
    if (fs::is_directory(s)) {
      throw InputError(what + ": " + name +
                       " is a folder; --force replaces files only, remove it yourself");
    }
    if (!fs::remove(p, ec) || ec) {
      throw InputError(what + ": cannot remove the old " + name + " (" + ec.message() + ")");
    }
  }
}

}  // namespace fleetmpc
