// The bridge command-line group: `bridge ardrone`, `bridge tello`, `mocap`.
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "bridge_process.hpp"
#include "commands.hpp"
#include "dds_support.hpp"
#include "mocap_process.hpp"
#include "service_config.hpp"

namespace fleetmpc {
namespace {

using namespace fleetmpc::bridge;
using service::FleetConfig;

struct Common {
  std::string config;
  int domain = -1;
  std::string prefix;
  double duration = 0.0;
  bool quiet = false;
  std::string identity;
};

void addCommon(CLI::App* cmd, Common& c) {
  cmd->add_option("--config", c.config,
                  "fleet configuration (FLEET.yaml): service.watchdog, shared_clock, domain, "
                  "topic prefix, ros2.prefix (default: the service defaults)");
  cmd->add_option("--domain", c.domain, "DDS domain id (overrides service.domain_id)")
      ->check(CLI::Range(0, 230));
  cmd->add_option("--topic-prefix", c.prefix, "topic name prefix (overrides service.topic_prefix)");
  cmd->add_option("--duration", c.duration, "stop after this many seconds (0: on SIGINT/SIGTERM)")
      ->check(CLI::Range(0.0, 1e7));
  cmd->add_flag("--quiet", c.quiet, "no event lines on stderr");
  cmd->add_option("--identity", c.identity,
                  "DDS Security identity NAME: NAME.crt, NAME.key, NAME-permissions.p7s in "
                  "service.security.folder (default: drone-ID for a bridge, mocap for the mocap)");
}

FleetConfig load(const Common& c) {
  FleetConfig f;
  if (!c.config.empty()) f = service::loadFleetConfig(c.config);
  if (c.domain >= 0) f.service.domain_id = c.domain;
  if (!c.prefix.empty()) f.service.topic_prefix = c.prefix;
  f.service.identity = c.identity;
  return f;
}

struct BridgeArgs {
  Common common;
  BridgeOptions opt;
  bool takeoff = false;
};

CLI::App* addBridge(CLI::App* group, const char* name, const char* help, DroneKind kind,
                    int& exit_code) {
  auto a = std::make_shared<BridgeArgs>();
  a->opt.kind = kind;
  CLI::App* cmd = group->add_subcommand(name, help);
  addCommon(cmd, a->common);
  cmd->add_option("--drone", a->opt.drone_id, "drone id (the fleet's drones[].id)")
      ->required()
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--ip", a->opt.ip, "the drone's IPv4 address (AR.Drone: 192.168.1.1)")
      ->required();
  cmd->add_flag("--takeoff", a->takeoff, "take off once the drone reports landed");
  cmd->add_option("--period", a->opt.period_s, "command period [s] (default 0.03)")
      ->check(CLI::Range(0.01, 0.1));
  cmd->add_option("--low-battery", a->opt.logic.low_battery_pct,
                  "land at or below this battery percentage (default 20)")
      ->check(CLI::Range(0.0, 100.0));
  cmd->add_option("--telemetry-timeout", a->opt.logic.telemetry_timeout_s,
                  "no valid telemetry this long [s]: link lost, hover (default 0.5)")
      ->check(CLI::Range(0.01, 10.0));
  cmd->add_option("--land-after", a->opt.logic.land_after_s,
                  "airborne without a command this long [s]: land (default 5; 0: hover on)")
      ->check(CLI::Range(0.0, 600.0));
  cmd->add_option("--land-timeout", a->opt.land_timeout_s,
                  "on SIGINT: wait this long [s] for the drone to report landed (default 10)")
      ->check(CLI::Range(0.0, 600.0));
  if (kind == DroneKind::kArdrone) {
    cmd->add_option("--at-port", a->opt.command_port, "the drone's AT command port (default 5556)")
        ->check(CLI::Range(1, 65535));
    cmd->add_option("--navdata-port", a->opt.telemetry_port,
                    "the drone's navdata port (default 5554)")
        ->check(CLI::Range(1, 65535));
  } else {
    cmd->add_option("--command-port", a->opt.command_port,
                    "the drone's command port (default 8889)")
        ->check(CLI::Range(1, 65535));
    cmd->add_option("--state-port", a->opt.telemetry_port,
                    "the local port the drone's state strings come to (default 8890)")
        ->check(CLI::Range(1, 65535));
  }
  cmd->add_option("--bind", a->opt.local_ip, "local IPv4 address of the bridge's sockets");
  cmd->callback([a, &exit_code] {
    const FleetConfig c = load(a->common);
    BridgeOptions o = a->opt;
    o.logic.watchdog_s = c.service.watchdog;
    o.logic.shared_clock = c.service.shared_clock;
    o.logic.takeoff = a->takeoff;
    o.duration_s = a->common.duration;
    o.quiet = a->common.quiet;
    service::installStopHandlers();
    BridgeReport r;
    try {
      r = runBridge(c, o);
    } catch (const std::invalid_argument& e) {
      throw InputError(e.what());
    }
    if (!o.quiet)
      std::printf(
          "bridge: %ld ticks, %ld commands flown, %ld watchdog hovers, %ld bad datagrams, "
          "drone %s\n",
          r.ticks, r.commands, r.watchdog_hovers, r.bad_datagrams, toString(r.final_state));
    exit_code = 0;
  });
  return cmd;
}

}  // namespace

void addBridgeCommands(CLI::App& app, int& exit_code) {
  CLI::App* bridge = app.add_subcommand(
      "bridge", "fly a real drone: commands from the manager, its protocol (UDP)");
  bridge->require_subcommand(1);
  addBridge(bridge, "ardrone", "Parrot AR.Drone 2.0 (AT commands, navdata)", DroneKind::kArdrone,
            exit_code);
  addBridge(bridge, "tello", "Ryze/DJI Tello (SDK 2.0 text commands, state string)",
            DroneKind::kTello, exit_code);

  struct MocapArgs {
    Common common;
    std::string drones;
    std::vector<std::string> bodies;
    MocapOptions opt;
  };
  auto m = std::make_shared<MocapArgs>();
  CLI::App* mocap = app.add_subcommand(
      "mocap", "motion capture in: ROS 2 PoseStamped per drone -> DroneState (DDS)");
  addCommon(mocap, m->common);
  mocap->add_option("--drones", m->drones,
                    "drone ids, comma-separated (default: every drone of --config)");
  mocap->add_option("--body", m->bodies,
                    "ID=NAME: drone ID's poses must carry rigid body NAME (header.frame_id)");
  mocap->add_option("--alpha", m->opt.filter.alpha, "alpha-beta filter: position gain (0.2)")
      ->check(CLI::Range(0.01, 1.0));
  mocap->add_option("--beta", m->opt.filter.beta, "alpha-beta filter: velocity gain (0.08)")
      ->check(CLI::Range(0.001, 1.99));
  mocap
      ->add_option("--max-jump", m->opt.filter.max_jump,
                   "a pose this far [m] from the prediction is a jump (0.3)")
      ->check(CLI::Range(0.001, 10.0));
  mocap
      ->add_option("--lost-after", m->opt.filter.lost_after,
                   "no pose this long [s]: the body is lost (0.1)")
      ->check(CLI::Range(0.001, 5.0));
  mocap->callback([m, &exit_code] {
    const FleetConfig c = load(m->common);
    MocapOptions o = m->opt;
    o.drones = parseIdList(m->drones, "--drones");
    if (o.drones.empty() && c.scenario.drones.empty())
      throw InputError("mocap: give --drones or a --config with drones");
    for (const std::string& b : m->bodies) {
      const std::size_t eq = b.find('=');
      const std::vector<int> id =
          eq == std::string::npos ? std::vector<int>{} : parseIdList(b.substr(0, eq), "--body");
      if (id.size() != 1 || eq + 1 >= b.size())
        throw InputError("--body: '" + b + "' is not ID=NAME");
      o.bodies[id[0]] = b.substr(eq + 1);
    }
    o.duration_s = m->common.duration;
    o.quiet = m->common.quiet;
    service::installStopHandlers();
    const MocapReport r = runMocap(c, o);
    if (!o.quiet)
      std::printf("mocap: %ld states, %ld poses rejected, %ld losses\n", r.states, r.rejected,
                  r.losses);
    exit_code = 0;
  });
}

}  // namespace fleetmpc
