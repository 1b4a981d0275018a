// The DDS service's command-line group: sim, serve, target, remove, mission, status, record.
#include <sched.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "clients.hpp"
#include "commands.hpp"
#include "dds_support.hpp"
#include "drone_simulator.hpp"
#include "fleet_manager.hpp"
#include "fleetmpc/fleet/runner.hpp"
#include "journal.hpp"
#include "run_output_dir.hpp"
#include "service_config.hpp"

namespace fleetmpc {
namespace {

// Times become int64 nanoseconds on a monotonic clock: bounded so that start + duration cannot
// overflow (1e7 s is 115 days). The fleet clock is the wall clock (ns since 1970: 1.8e9 s in
// 2026), so a fleet-clock time may reach 4e9 s (2096); int64 ns hold 9.2e9 s.
constexpr double kMaxDurationS = 1e7;
constexpr double kMaxClockS = 4e9;

using namespace fleetmpc::service;

// Options every service command shares: where to talk, and as whom (DDS Security).
struct Where {
  std::string config;
  int domain = -1;  // -1: from the config (or 0)
  std::string prefix;
  std::string identity;  // empty: the command's default (service.security)
};

void addWhere(CLI::App* cmd, Where& w, bool config_required) {
  auto* c = cmd->add_option("--config", w.config, "fleet configuration (FLEET.yaml)");
  if (config_required) c->required();
  cmd->add_option("--domain", w.domain, "DDS domain id (overrides service.domain_id)")
      ->check(CLI::Range(0, 230));
  cmd->add_option("--topic-prefix", w.prefix, "topic name prefix (overrides service.topic_prefix)");
  cmd->add_option("--identity", w.identity,
                  "DDS Security identity NAME: NAME.crt, NAME.key, NAME-permissions.p7s in "
                  "service.security.folder (default: manager for serve; drone-<id> or sim for "
                  "sim; client-operator for the clients)");
}

FleetConfig loadWith(const Where& w) {
  FleetConfig c = loadFleetConfig(w.config);
  if (w.domain >= 0) c.service.domain_id = w.domain;
  if (!w.prefix.empty()) c.service.topic_prefix = w.prefix;
  c.service.identity = w.identity;
  return c;
}

// The clients' identity by default (tools/make-certs.sh --clients operator).
constexpr const char* kDefaultClientIdentity = "client-operator";

Endpoint endpointOf(const Where& w) {
  Endpoint ep;
  if (!w.config.empty()) {
    const FleetConfig c = loadWith(w);
    ep.domain_id = c.service.domain_id;
    ep.topic_prefix = c.service.topic_prefix;
    ep.security = resolveSecurity(c.service, kDefaultClientIdentity);
  } else {
    if (!w.identity.empty()) {
      throw InputError("--identity " + w.identity +
                       ": needs --config (a fleet configuration with service.security)");
    }
    if (w.domain >= 0) ep.domain_id = w.domain;
    if (!w.prefix.empty()) ep.topic_prefix = w.prefix;
  }
  return ep;
}

// Real-time placement of a process that runs a control loop (serve, sim): SCHED_FIFO at a
// priority and/or pinned to one CPU. Set on the main thread before DDS starts, so Cyclone's
// threads inherit both. README "Service (DDS)": on a shared VM the 2 ms latency target needs it.
struct Realtime {
  int priority = 0;  // 0: default scheduling
  int cpu = -1;      // -1: any CPU
};

void addRealtime(CLI::App* cmd, Realtime& rt) {
  cmd->add_option("--rt-priority", rt.priority,
                  "run SCHED_FIFO at this priority, 1-99 (needs root or CAP_SYS_NICE)")
      ->check(CLI::Range(1, 99));
  cmd->add_option("--cpu", rt.cpu, "pin the process (every thread) to this CPU")
      ->check(CLI::NonNegativeNumber);
}

void applyRealtime(const Realtime& rt) {
  if (rt.cpu >= 0) {
    cpu_set_t allowed;
    CPU_ZERO(&allowed);
    if (sched_getaffinity(0, sizeof allowed, &allowed) != 0 || rt.cpu >= CPU_SETSIZE ||
        !CPU_ISSET(rt.cpu, &allowed)) {
      throw InputError("--cpu " + std::to_string(rt.cpu) + ": not a CPU this process may use (" +
                       std::to_string(CPU_COUNT(&allowed)) + " available)");
    }
    cpu_set_t one;
    CPU_ZERO(&one);
    CPU_SET(rt.cpu, &one);
    if (sched_setaffinity(0, sizeof one, &one) != 0) {
      throw InputError("--cpu " + std::to_string(rt.cpu) + ": " + std::strerror(errno));
    }
  }
  if (rt.priority > 0) {
    sched_param param{};
    param.sched_priority = rt.priority;
    if (sched_setscheduler(0, SCHED_FIFO, &param) != 0) {
      const int e = errno;
      throw InputError("--rt-priority " + std::to_string(rt.priority) + ": SCHED_FIFO refused (" +
                       std::strerror(e) + (e == EPERM ? "; needs root or CAP_SYS_NICE)" : ")"));
    }
  }
}

// `sim --drones 1,3`: ids of the configuration (empty text: all drones).
std::vector<int> parseDroneIds(const std::string& text, const FleetConfig& c) {
  const std::vector<int> ids = parseIdList(text, "--drones");
  for (const int id : ids) {
    bool configured = false;
    for (const DroneSpec& d : c.scenario.drones) configured = configured || d.id == id;
    if (!configured) {
      throw InputError("--drones: drone " + std::to_string(id) + " is not in the configuration");
    }
  }
  return ids;
}

}  // namespace

void addServiceCommands(CLI::App& app, int& exit_code) {
  // --- serve ---
  struct ServeArgs {
    Where where;
    Realtime rt;
    double duration = 0.0, period = 0.0;
    bool lockstep = false, quiet = false;
    std::string journal;
    bool no_journal = false;
  };
  auto sa = std::make_shared<ServeArgs>();
  CLI::App* serve =
      app.add_subcommand("serve", "fleet manager: states and targets in, commands out (DDS)");
  addWhere(serve, sa->where, true);
  serve
      ->add_option("--duration", sa->duration,
                   "stop after this many seconds (0: on SIGINT/SIGTERM)")
      ->check(CLI::Range(0.0, kMaxDurationS));
  serve->add_option("--period", sa->period, "control period [s] (overrides the configuration)")
      ->check(CLI::PositiveNumber);
  serve->add_flag("--lockstep", sa->lockstep,
                  "update on each new set of states (with sim --lockstep)");
  serve->add_flag("--quiet", sa->quiet, "no event lines on stderr");
  auto* journal = serve->add_option(
      "--journal", sa->journal,
      "target journal (overrides service.journal; default: "
      "${XDG_STATE_HOME:-$HOME/.local/state}/fleetmpc/manager-<domain>-<manager_id>.journal; "
      "with --lockstep none unless given)");
  serve->add_flag("--no-journal", sa->no_journal, "keep no target journal")->excludes(journal);
  addRealtime(serve, sa->rt);
  serve->callback([sa, &exit_code] {
    FleetConfig c = loadWith(sa->where);
    if (sa->period > 0) {
      c.scenario.solver.sampling_period = sa->period;
      c.scenario.validate();
    }
    applyRealtime(sa->rt);
    installStopHandlers();
    ManagerOptions o;
    o.duration_s = sa->duration;
    o.lockstep = sa->lockstep;
    o.quiet = sa->quiet;
    // Lock-step runs on a simulated clock: a journal of them is kept only when asked for by name.
    if (!sa->journal.empty()) {
      o.journal_path = sa->journal;
    } else if (!sa->no_journal && !sa->lockstep) {
      o.journal_path = !c.service.journal.empty()
                           ? c.service.journal
                           : defaultJournalPath(c.service.domain_id, c.service.manager_id);
    }
    const ManagerReport r = runFleetManager(c, o);
    std::printf(
        "serve: %llu updates, %llu deadline misses, %llu controller rebuilds, %llu in-place "
        "resizes, solve us p50 %.0f p99 %.0f max %.0f, latest start %.1f ms, longest update "
        "%.1f ms, %llu braking commands, %llu plan-unsafe commands, %llu paths planned (longest "
        "%.1f ms), %llu tries round parked drones, %llu waits off another's way\n",
        static_cast<unsigned long long>(r.updates),
        static_cast<unsigned long long>(r.deadline_misses),
        static_cast<unsigned long long>(r.rebuilds),
        static_cast<unsigned long long>(r.in_place_resizes), r.solve_us_p50, r.solve_us_p99,
        r.solve_us_max, r.max_start_late_ms, r.max_update_ms,
        static_cast<unsigned long long>(r.brake_commands),
        static_cast<unsigned long long>(r.plan_unsafe_commands),
        static_cast<unsigned long long>(r.paths_planned), r.max_plan_s * 1e3,
        static_cast<unsigned long long>(r.drone_replans),
        static_cast<unsigned long long>(r.yields));
    exit_code = 0;
  });

  // --- sim ---
  struct SimArgs {
    Where where;
    Realtime rt;
    double duration = 0.0, period = 0.0;
    bool lockstep = false, paced = false, quiet = false;
    std::string drones, truth, command_log;
  };
  auto si = std::make_shared<SimArgs>();
  CLI::App* sim = app.add_subcommand("sim", "simulated drones: states out, commands in (DDS)");
  addWhere(sim, si->where, true);
  sim->add_option("--duration", si->duration,
                  "stop after this many seconds (simulated with --lockstep; 0: on a signal)")
      ->check(CLI::Range(0.0, kMaxDurationS));
  sim->add_option("--period", si->period,
                  "control period [s] for --lockstep (overrides the configuration)")
      ->check(CLI::PositiveNumber);
  sim->add_flag("--lockstep", si->lockstep, "step with the manager (deterministic, as `run`)");
  sim->add_flag("--paced", si->paced, "with --lockstep: one step per control period of wall time");
  sim->add_flag("--quiet", si->quiet, "no summary line");
  sim->add_option("--drones", si->drones,
                  "serve only these ids of the configuration, comma-separated (default: all)");
  sim->add_option("--truth", si->truth,
                  "write the true state of each drone at every state tick to this CSV "
                  "(mono_ns,drone,x,y,z,psi,vx,vy,hovering)");
  sim->add_option("--command-log", si->command_log,
                  "write a CSV row per command received "
                  "(mono_ns,drone,mode,state_seq,state_age_s,computed_age_s,applied)");
  addRealtime(sim, si->rt);
  sim->callback([si, &exit_code] {
    FleetConfig c = loadWith(si->where);
    if (si->period > 0) {
      c.scenario.solver.sampling_period = si->period;
      c.scenario.validate();
    }
    if (si->paced && !si->lockstep) throw InputError("--paced: needs --lockstep");
    applyRealtime(si->rt);
    installStopHandlers();
    SimulatorOptions o;
    o.duration_s = si->duration;
    o.lockstep = si->lockstep;
    o.paced = si->paced;
    o.quiet = si->quiet;
    o.drones = parseDroneIds(si->drones, c);
    o.truth_path = si->truth;
    o.command_log_path = si->command_log;
    const SimulatorReport r = runDroneSimulator(c, o);
    const Percentiles p = percentiles(r.latency_us);
    if (!si->quiet) {
      std::printf(
          "sim: %ld steps, %ld watchdog hovers, latency state->command us p50 %.0f p99 %.0f "
          "max %.0f (%zu samples), %ld rogue commands ignored\n",
          r.steps, r.watchdog_hovers, p.median, p.p99, p.max, r.latency_us.size(),
          r.rogue_commands);
    }
    exit_code = 0;
  });

  // --- target ---
  struct TargetArgs {
    Where where;
    int drone = -1;
    std::string pos;
    double wait = 5.0, confirm = 5.0;
  };
  auto ta = std::make_shared<TargetArgs>();
  CLI::App* target = app.add_subcommand("target", "set one drone's target (DDS)");
  addWhere(target, ta->where, false);
  target->add_option("--drone", ta->drone, "drone id")->required()->check(CLI::NonNegativeNumber);
  target->add_option("--pos", ta->pos, "x,y,z[,yaw] in metres and radians")->required();
  target->add_option("--wait", ta->wait, "seconds to wait for a fleet manager")
      ->check(CLI::PositiveNumber);
  target
      ->add_option("--confirm-timeout", ta->confirm,
                   "seconds to wait for the fleet manager's confirmation (exit 1 without)")
      ->check(CLI::Range(0.0, kMaxDurationS));
  target->callback([ta, &exit_code] {
    const Vec6 x = parsePosition(ta->pos);
    const Endpoint ep = endpointOf(ta->where);
    TargetConfirmation c;
    if (!publishTarget(ep, ta->drone, x, ta->wait, ta->confirm, &c)) {
      std::fprintf(stderr, "fleetmpc target: no fleet manager on domain %d within %.1f s\n",
                   ep.domain_id, ta->wait);
      exit_code = 1;
      return;
    }
    exit_code = reportConfirmations("fleetmpc target", {c}, ta->confirm);
    if (exit_code != 0) return;
    std::printf("target for drone %d: (%.3f, %.3f, %.3f, yaw %.3f), seq %llu confirmed\n",
                ta->drone, x[0], x[1], x[2], x[3], static_cast<unsigned long long>(c.seq));
  });

  // --- remove ---
  struct RemoveArgs {
    Where where;
    int drone = -1;
    double wait = 5.0;
  };
  auto rm = std::make_shared<RemoveArgs>();
  CLI::App* remove = app.add_subcommand(
      "remove",
      "tell the manager a drone nobody hears (stale or lost) is down or gone: no longer an "
      "obstacle (DDS); refused while its states arrive");
  addWhere(remove, rm->where, false);
  remove->add_option("--drone", rm->drone, "drone id")->required()->check(CLI::NonNegativeNumber);
  remove->add_option("--wait", rm->wait, "seconds to wait for the manager's answer")
      ->check(CLI::PositiveNumber);
  remove->callback(
      [rm, &exit_code] { exit_code = requestRemoval(endpointOf(rm->where), rm->drone, rm->wait); });

  // --- mission ---
  struct MissionArgs {
    Where where;
    std::string file;
    double t0 = -1.0, lead = 0.5, duration = 0.0, confirm = 5.0;
    bool quiet = false;
  };
  auto ma = std::make_shared<MissionArgs>();
  CLI::App* mission = app.add_subcommand("mission", "publish a timed target schedule (DDS)");
  mission->add_option("mission", ma->file, "mission YAML file")->required();
  addWhere(mission, ma->where, false);
  mission
      ->add_option(
          "--t0", ma->t0,
          "fleet-clock time [s] of mission time 0 (0 with --lockstep runs; default: now + lead)")
      ->check(CLI::Range(0.0, kMaxClockS));
  mission->add_option("--lead", ma->lead, "default t0 = now + lead [s]")
      ->check(CLI::Range(0.0, kMaxDurationS));
  mission->add_option("--duration", ma->duration, "keep the schedule published this long [s]")
      ->check(CLI::Range(0.0, kMaxDurationS));
  mission
      ->add_option("--confirm-timeout", ma->confirm,
                   "seconds to wait for the fleet manager's confirmation of every target")
      ->check(CLI::Range(0.0, kMaxDurationS));
  mission->add_flag("--quiet", ma->quiet, "no summary line");
  mission->callback([ma, &exit_code] {
    const Mission m = loadMission(ma->file);
    const Endpoint ep = endpointOf(ma->where);
    installStopHandlers();
    const int64_t t0 =
        ma->t0 >= 0 ? std::llround(ma->t0 * 1e9) : wallNs() + std::llround(ma->lead * 1e9);
    const std::vector<TargetConfirmation> c =
        runMission(ep, m, t0, ma->duration, ma->quiet, ma->confirm);
    exit_code = reportConfirmations("fleetmpc mission", c, ma->confirm);
  });

  // --- status ---
  struct StatusArgs {
    Where where;
    double refresh = 0.5, duration = 0.0, wait = 5.0;
    bool once = false;
  };
  auto st = std::make_shared<StatusArgs>();
  CLI::App* status = app.add_subcommand("status", "show the fleet status (DDS), a line per drone");
  addWhere(status, st->where, false);
  status->add_option("--refresh", st->refresh, "seconds between refreshes")
      ->check(CLI::PositiveNumber);
  status->add_option("--duration", st->duration, "stop after this many seconds")
      ->check(CLI::Range(0.0, kMaxDurationS));
  status->add_flag("--once", st->once, "print the next status and exit");
  status->add_option("--wait", st->wait, "with --once: seconds to wait for a status")
      ->check(CLI::PositiveNumber);
  status->callback([st, &exit_code] {
    const Endpoint ep = endpointOf(st->where);
    installStopHandlers();
    const bool got = runStatus(ep, st->refresh, st->duration, st->once, st->wait);
    if (st->once && !got) {
      std::fprintf(stderr, "fleetmpc status: no fleet status on domain %d within %.1f s\n",
                   ep.domain_id, st->wait);
      exit_code = 1;
      return;
    }
    exit_code = 0;
  });

  // --- record ---
  struct RecordArgs {
    Where where;
    RecordOptions opt;
    bool force = false;
  };
  auto ra = std::make_shared<RecordArgs>();
  CLI::App* record =
      app.add_subcommand("record", "record the fleet's updates as trajectory.csv and summary.json");
  addWhere(record, ra->where, false);
  record->add_option("--out", ra->opt.out_dir, "output folder: new or empty, or --force")
      ->required();
  record->add_flag("--force", ra->force,
                   "use a non-empty --out folder: replace the files a run writes there, keep the "
                   "rest");
  record->add_option("--name", ra->opt.name, "scenario name in summary.json");
  record->add_option("--duration", ra->opt.duration_s, "stop after this many seconds")
      ->check(CLI::Range(0.0, kMaxDurationS));
  record->add_option("--updates", ra->opt.updates, "stop after this many updates")
      ->check(CLI::NonNegativeNumber);
  record->add_option("--idle", ra->opt.idle_s, "stop when no status came for this many seconds")
      ->check(CLI::NonNegativeNumber);
  record->callback([ra, &exit_code] {
    const Endpoint ep = endpointOf(ra->where);
    prepareOutputDir(ra->opt.out_dir, ra->force, "record");  // before any DDS entity
    installStopHandlers();
    const long n = runRecord(ep, ra->opt);
    std::printf("record: %ld updates written to %s\n", n, ra->opt.out_dir.c_str());
    exit_code = n > 0 ? 0 : 1;
  });
}

}  // namespace fleetmpc
