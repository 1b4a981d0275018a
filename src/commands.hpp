#pragma once
// The fleetmpc command line is assembled from per-layer command groups, each in its own source
// file. A group registers CLI11 subcommands whose callbacks do the work and set `exit_code`.
#include <CLI/CLI.hpp>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace fleetmpc {

/// Bad user input that is not a scenario file (a map file, a command-line value, a DDS sample):
/// the message names the thing and the fault. Exit code 2, like a ConfigError.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A comma-separated list of drone ids ("1,3"; empty: none), for the option named `option`
/// (sim --drones, mocap --drones, mocap --body ID=NAME). InputError naming the option and the item
/// for anything but a non-negative integer.
inline std::vector<int> parseIdList(const std::string& text, const std::string& option) {
  std::vector<int> ids;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    std::size_t used = 0;
    int id = -1;
    try {
      id = std::stoi(item, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != item.size() || id < 0)
      throw InputError(option + ": '" + item + "' is not a drone id (expected e.g. 1,3)");
    ids.push_back(id);
  }
  return ids;
}

/// run, bench (fleetmpc_main.cpp).
void addRunCommands(CLI::App& app, int& exit_code);
/// map info, map make (map_commands.cpp).
void addMapCommands(CLI::App& app, int& exit_code);
/// sim, serve, target, mission, status, record (service/service_commands.cpp).
void addServiceCommands(CLI::App& app, int& exit_code);
/// bridge ardrone, bridge tello, mocap (bridge/bridge_commands.cpp).
void addBridgeCommands(CLI::App& app, int& exit_code);

}  // namespace fleetmpc
