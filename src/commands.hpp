#pragma once
// The fleetmpc command line is assembled from per-layer command groups, each in its own source
// file. A group registers CLI11 subcommands whose callbacks do the work and set `exit_code`.
#include <CLI/CLI.hpp>
#include <stdexcept>

namespace fleetmpc {

/// Bad user input that is not a scenario file (a map file, a command-line value, a DDS sample):
/// the message names the thing and the fault. Exit code 2, like a ConfigError.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// run, bench (fleetmpc_main.cpp).
void addRunCommands(CLI::App& app, int& exit_code);
/// map info, map make (map_commands.cpp).
void addMapCommands(CLI::App& app, int& exit_code);
/// sim, serve, target, mission, status, record (service/service_commands.cpp).
void addServiceCommands(CLI::App& app, int& exit_code);
/// bridge ardrone, bridge tello, mocap (bridge/bridge_commands.cpp).
void addBridgeCommands(CLI::App& app, int& exit_code);

}  // namespace fleetmpc
