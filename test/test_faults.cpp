// Fault suite (ctest labels faults, e2e): a real-time fleet flight with real processes, one
// `fleetmpc sim --drones ID --truth ... --command-log ...` per drone (so one drone can be faulted
// alone), `serve` and `mission`, with one fault injected into the flight. From the simulators'
// truth logs (the plant's true state at every 10 ms tick, CLOCK_MONOTONIC) and command logs (the
// age of the state each command was computed from) the test computes what the product must hold
// in every fault, at any moment of the flight:
//   - the minimum distance between any two drones' TRUE positions >= 0.52 m (two AR.Drone frames);
//   - no tracking command (mode 0) computed from a state older than stale_after + one period;
// plus the fault's own reaction where one is specified. Every test prints one line
//   FAULTROW fault=... fleet=... expected=... reaction_s=... min_sep=... min_sep_faulted=...
//   max_age=... verdict=PASS|FAIL
// which tools/faults.sh turns into a table (docs/faults.md).
//
// CI subset (the flights run one at a time: 14-19 s each on swap4, 18-22 s on circle8; the suite
// must stay under 8 minutes on CI's 2 cores): every fault on swap4; on circle8 the drone-silent
// faults (sim SIGSTOP never resumed, sim kill -9, link cut) and the manager's death (serve kill -9
// and restart); the control flight on swap4. 18 flights, 4 min 49 s on the development VM.
// FLEETMPC_FAULTS_ALL=1 (tools/faults.sh) runs every fault on both fleets (28 flights, ~9 min).
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "dds_support.hpp"
#include "e2e_support.hpp"
#include "service_config.hpp"

namespace fs = std::filesystem;
using namespace fleetmpc;
using namespace fleetmpc::service;
using namespace fleetmpc::e2e;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// Required of the product [m], any two true positions: two frames of the fleets' drones
// (drones[].radius, an AR.Drone 2.0's 0.26 m) never touch.
const double kMinSeparation = 2.0 * DroneSpec{}.radius;

struct FleetCase {
  std::string name;
  std::string fleet;    // config/...
  std::string mission;  // config/missions/...
  int faulted;          // the drone a drone fault hits: it crosses the centre like all others
  double flight_s;      // from the targets' switch until every drone should have arrived
  int domain_offset;
};

// `fleetmpc run`: swap4 arrives 9.7 s after the switch, circle8 14.8 s.
const FleetCase kSwap4{"swap4", "fleet_swap4.yaml", "swap4.yaml", 1, 12.0, 0};
const FleetCase kCircle8{"circle8", "fleet_circle8.yaml", "circle8.yaml", 0, 16.0, 1};

// Test names and gtest's parameter print: the fleet's name.
void PrintTo(const FleetCase& c, std::ostream* os) {
  *os << c.name;
}

enum class Fault {
  kSimStopResume,   // the faulted drone's sim SIGSTOPped mid-swap, continued after 3 s
  kSimStopForever,  // ... never continued
  kSimKill,         // ... kill -9
  kLinkCut,         // its sim in a network namespace; the veth link set down
  kServeKill,       // serve kill -9 1 s into the swap, restarted 3 s later
  kServeStop1,      // serve SIGSTOP 1.5 s, SIGCONT
  kServeStop5,      // serve SIGSTOP 5 s, SIGCONT
  kServeRestart,    // serve SIGTERM mid-flight, started again at once
  kNaNStates,       // NaN/Inf states for one drone id from a test writer at ~10 kHz
  kSimBurst,        // the faulted drone's sim SIGSTOPped 0.2 s: no stale, no hover
  kSimReadmit,      // a drone's sim killed and relaunched (before the swap): readmitted < 1 s
  kLoss20,          // 20 % of every datagram lost (Cyclone Internal/Test/XmitLossiness)
  kCpuStarvation,   // two busy loops beside the flight (nothing niced)
  kNone,            // the control flight: the harness itself measures no violation
};

const char* faultName(Fault f) {
  switch (f) {
    case Fault::kSimStopResume:
      return "sim_sigstop_3s";
    case Fault::kSimStopForever:
      return "sim_sigstop_forever";
    case Fault::kSimKill:
      return "sim_kill9";
    case Fault::kLinkCut:
      return "drone_link_cut";
    case Fault::kServeKill:
      return "serve_kill9_restart3s";
    case Fault::kServeStop1:
      return "serve_sigstop_1.5s";
    case Fault::kServeStop5:
      return "serve_sigstop_5s";
    case Fault::kServeRestart:
      return "serve_restart";
    case Fault::kNaNStates:
      return "nan_inf_states";
    case Fault::kSimBurst:
      return "sim_burst_0.2s";
    case Fault::kSimReadmit:
      return "sim_restart_readmit";
    case Fault::kLoss20:
      return "loss_20pct";
    case Fault::kCpuStarvation:
      return "cpu_starvation";
    case Fault::kNone:
      return "none";
  }
  return "?";
}

// The CI subset (header comment).
bool inCiSubset(Fault f, const FleetCase& fc) {
  if (fc.name == "swap4") return true;
  return f == Fault::kSimStopForever || f == Fault::kSimKill || f == Fault::kLinkCut ||
         f == Fault::kServeKill;
}

struct TruthRow {
  int64_t t;
  double x, y, z;
  bool hovering;
};

struct CommandRow {
  int64_t t;
  int mode;
  double age;
};

std::vector<std::vector<double>> readCsv(const fs::path& p) {
  std::vector<std::vector<double>> rows;
  std::ifstream in(p);
  std::string line;
  std::getline(in, line);  // header
  while (std::getline(in, line)) {
    std::vector<double> v;
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) {
      char* end = nullptr;
      v.push_back(std::strtod(cell.c_str(), &end));
      if (end == cell.c_str()) v.back() = kNaN;
    }
    rows.push_back(std::move(v));
  }
  return rows;
}

// What the status collector keeps of a FleetStatus.
struct StatusEntry {
  uint32_t id;
  uint8_t mode;
  double ref_x, ref_y;
  uint32_t seq_gaps;  // states missing between accepted ones (lost)
};
struct StatusRecord {
  int64_t received_ns;  // CLOCK_MONOTONIC in the test
  std::vector<StatusEntry> drones;
  std::vector<std::pair<std::string, int64_t>> events;  // (code, drone)
};

// Takes every FleetStatus (keep-all reader) and every command the test sees, on its own thread.
class Collector {
 public:
  explicit Collector(Peer& peer) : peer_(peer) {
    command_reader_ =
        makeCommandEndpoint(peer_.topics.participant, peer_.topics.command, Role::kReader);
    thread_ = std::thread([this] { loop(); });
  }
  ~Collector() {
    stop_ = true;
    thread_.join();
  }
  std::vector<StatusRecord> records() {
    std::lock_guard<std::mutex> lock(mutex_);
    return records_;
  }
  long commands() const { return commands_; }
  long nonFiniteCommands() const { return non_finite_; }

 private:
  void loop() {
    while (!stop_) {
      void* samples[16] = {nullptr};
      dds_sample_info_t infos[16];
      int n = dds_take(peer_.status_reader, samples, infos, 16, 16);
      if (n > 0) {
        const int64_t now = monotonicNs();
        std::lock_guard<std::mutex> lock(mutex_);
        for (int i = 0; i < n; ++i) {
          if (!infos[i].valid_data) continue;
          const auto& st = *static_cast<const fleetmpc_msg_FleetStatus*>(samples[i]);
          StatusRecord r;
          r.received_ns = now;
          for (uint32_t k = 0; k < st.drones._length; ++k) {
            const auto& e = st.drones._buffer[k];
            r.drones.push_back({e.drone_id, e.mode, e.ref[0], e.ref[1], e.seq_gaps});
          }
          for (uint32_t k = 0; k < st.events._length; ++k) {
            r.events.emplace_back(st.events._buffer[k].code, st.events._buffer[k].drone_id);
          }
          records_.push_back(std::move(r));
        }
        dds_return_loan(peer_.status_reader, samples, n);
      }
      n = dds_take(command_reader_, samples, infos, 16, 16);
      if (n > 0) {
        for (int i = 0; i < n; ++i) {
          if (!infos[i].valid_data) continue;
          const auto& c = *static_cast<const fleetmpc_msg_VelocityCommand*>(samples[i]);
          ++commands_;
          if (!std::isfinite(c.u_f) || !std::isfinite(c.u_s) || !std::isfinite(c.u_z) ||
              !std::isfinite(c.u_psi)) {
            ++non_finite_;
          }
        }
        dds_return_loan(command_reader_, samples, n);
      }
      dds_sleepfor(DDS_MSECS(2));
    }
  }
  Peer& peer_;
  Entity command_reader_;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::mutex mutex_;
  std::vector<StatusRecord> records_;
  std::atomic<long> commands_{0}, non_finite_{0};
};

std::string loopbackXml(const std::string& extra_internal) {
  std::string xml =
      "<CycloneDDS xmlns=\"https://cdds.io/config\"><Domain Id=\"any\"><General><Interfaces>"
      "<NetworkInterface address=\"127.0.0.1\"/></Interfaces><AllowMulticast>false"
      "</AllowMulticast></General><Discovery><ParticipantIndex>auto</ParticipantIndex>"
      "<MaxAutoParticipantIndex>32</MaxAutoParticipantIndex><Peers><Peer Address=\"localhost\"/>"
      "</Peers></Discovery>";
  if (!extra_internal.empty()) xml += "<Internal>" + extra_internal + "</Internal>";
  return xml + "</Domain></CycloneDDS>";
}

// Cyclone on one veth end, discovery by unicast to both ends (root and namespace).
std::string vethXml(const std::string& own, const std::string& other) {
  return "<CycloneDDS xmlns=\"https://cdds.io/config\"><Domain Id=\"any\"><General><Interfaces>"
         "<NetworkInterface address=\"" +
         own +
         "\"/></Interfaces><AllowMulticast>false</AllowMulticast></General><Discovery>"
         "<ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>32"
         "</MaxAutoParticipantIndex><Peers><Peer Address=\"" +
         own + "\"/><Peer Address=\"" + other + "\"/></Peers></Discovery></Domain></CycloneDDS>";
}

int shell(const std::string& cmd) {
  return std::system((cmd + " >/dev/null 2>&1").c_str());
}

bool serveHasJournal() {
  static const bool has = [] {
    std::FILE* p = popen((kCli + " serve --help 2>&1").c_str(), "r");
    if (!p) return false;
    std::string out;
    char buf[512];
    while (std::fgets(buf, sizeof buf, p)) out += buf;
    pclose(p);
    return out.find("--journal") != std::string::npos;
  }();
  return has;
}

void sleepUntil(int64_t mono_ns) {
  const int64_t now = monotonicNs();
  if (mono_ns > now) std::this_thread::sleep_for(std::chrono::nanoseconds(mono_ns - now));
}

std::string fmt(double v, int digits = 3) {
  if (!std::isfinite(v)) return "-";
  char b[32];
  std::snprintf(b, sizeof b, "%.*f", digits, v);
  return b;
}

class Faults : public ::testing::TestWithParam<FleetCase> {
 protected:
  void SetUp() override {
    fc_ = GetParam();
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    std::string name = std::string(info->name()) + "_" + std::to_string(getpid());
    std::replace(name.begin(), name.end(), '/', '_');
    dir_ = fs::temp_directory_path() / ("fleetmpc_faults_" + name);
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    fleet_path_ = kConfig + "/" + fc_.fleet;
    cfg_ = loadFleetConfig(fleet_path_);
    for (const DroneSpec& d : cfg_.scenario.drones) {
      ids_.push_back(d.id);
      start_[d.id] = d.initial_state.head<3>();
      goal_[d.id] = d.targets.back().state.head<3>();
    }
  }
  void TearDown() override {
    collector_.reset();
    mission_.reset();
    sims_.clear();
    serves_.clear();
    others_.clear();
    peer_.reset();
    if (domain_handle_ > 0) dds_delete(domain_handle_);
    if (!netns_.empty()) {
      shell("ip netns del " + netns_);
      shell("ip link del " + veth_root_);
    }
    if (!HasFailure() && !std::getenv("FLEETMPC_FAULTS_KEEP")) fs::remove_all(dir_);
  }

  bool skipOutsideCi(Fault f) { return !std::getenv("FLEETMPC_FAULTS_ALL") && !inCiSubset(f, fc_); }

  // Domains 100-140: 2 per fault (one per fleet).
  void setDomain(Fault f) { domain_ = 100 + 2 * static_cast<int>(f) + fc_.domain_offset; }

  std::string writeFile(const std::string& name, const std::string& text) {
    const fs::path p = dir_ / name;
    std::ofstream(p) << text;
    return p.string();
  }

  // The test's own participant (status, commands), optionally with its own Cyclone config.
  void startPeer(const std::string& xml = "") {
    if (!xml.empty()) {
      domain_handle_ = dds_create_domain(static_cast<dds_domainid_t>(domain_), xml.c_str());
      ASSERT_GT(domain_handle_, 0) << "dds_create_domain " << domain_;
    }
    peer_ = std::make_unique<Peer>(domain_);
    collector_ = std::make_unique<Collector>(*peer_);
  }

  std::vector<std::string> serveArgs() {
    std::vector<std::string> a{kCli,         "serve",    "--config",
                               fleet_path_,  "--domain", std::to_string(domain_),
                               "--duration", "100"};
    if (serveHasJournal()) {
      a.push_back("--journal");
      a.push_back((dir_ / "journal").string());
    }
    return a;
  }
  Process& startServe() {
    const int k = static_cast<int>(serves_.size());
    serves_.push_back(std::make_unique<Process>(
        serveArgs(), (dir_ / ("serve_" + std::to_string(k) + ".log")).string(), env_));
    return *serves_.back();
  }
  Process& serve() { return *serves_.back(); }

  Process& startSim(int id, const std::vector<std::string>& prefix = {},
                    const std::vector<std::string>& env = {}) {
    const std::string tag = std::to_string(id) + "_" + std::to_string(sim_instances_[id]++);
    std::vector<std::string> a = prefix;
    for (const std::string& s :
         {kCli, std::string("sim"), std::string("--config"), fleet_path_, std::string("--domain"),
          std::to_string(domain_), std::string("--drones"), std::to_string(id),
          std::string("--truth"), (dir_ / ("truth_" + tag + ".csv")).string(),
          std::string("--command-log"), (dir_ / ("cmd_" + tag + ".csv")).string(),
          std::string("--duration"), std::string("100")}) {
      a.push_back(s);
    }
    auto p = std::make_unique<Process>(a, (dir_ / ("sim_" + tag + ".log")).string(),
                                       env.empty() ? env_ : env);
    Process& ref = *p;
    sims_[id] = std::move(p);
    return ref;
  }

  // serve and one sim per drone; the faulted drone's sim may get a prefix (ip netns exec).
  void startFleet(const std::vector<std::string>& faulted_prefix = {},
                  const std::vector<std::string>& faulted_env = {}) {
    startServe();
    for (int id : ids_) {
      if (id == fc_.faulted && !faulted_prefix.empty()) {
        startSim(id, faulted_prefix, faulted_env);
      } else {
        startSim(id);
      }
    }
  }

  bool allTracking(const StatusRecord& r) const {
    int n = 0;
    for (const StatusEntry& e : r.drones) n += e.mode == fleetmpc_msg_MODE_TRACKING;
    return n == static_cast<int>(ids_.size());
  }

  // Waits for a status with every drone tracking (all joined).
  bool waitAllJoined(double timeout_s) {
    const int64_t end = monotonicNs() + static_cast<int64_t>(timeout_s * 1e9);
    while (monotonicNs() < end) {
      for (const StatusRecord& r : collector_->records()) {
        if (allTracking(r)) {
          joined_ns_ = r.received_ns;
          return true;
        }
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    return false;
  }

  // Starts the mission and waits for the update that applies the swap targets.
  bool startMissionAndWaitSwitch() {
    mission_ = std::make_unique<Process>(
        std::vector<std::string>{kCli, "mission", kConfig + "/missions/" + fc_.mission, "--domain",
                                 std::to_string(domain_), "--duration", "100"},
        (dir_ / "mission.log").string(), env_);
    const int64_t end = monotonicNs() + 15'000'000'000LL;
    const Vec3 s = start_[fc_.faulted];
    while (monotonicNs() < end) {
      for (const StatusRecord& r : collector_->records()) {
        for (const StatusEntry& e : r.drones) {
          if (static_cast<int>(e.id) == fc_.faulted &&
              std::hypot(e.ref_x - s[0], e.ref_y - s[1]) > 0.5) {
            switch_ns_ = r.received_ns;
            return true;
          }
        }
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return false;
  }

  int64_t at(double s_after_switch) const {
    return switch_ns_ + static_cast<int64_t>(s_after_switch * 1e9);
  }

  // Flies until switch + flight_s + extra, then stops everything (the sims flush their logs).
  void finishFlight(double extra_s = 0.0) {
    sleepUntil(at(fc_.flight_s + extra_s));
    end_ns_ = monotonicNs();
    records_ = collector_->records();
    mission_->stop();
    for (auto& [id, p] : sims_) p->stop();
    for (auto& p : serves_) p->stop();
  }

  struct Metrics {
    double min_sep = kNaN, min_sep_faulted = kNaN, max_age = kNaN;
    double min_sep_t = kNaN;  // s after the switch
    int pair_a = -1, pair_b = -1;
    long tracking_commands = 0;
    long applied_too_old = 0;  ///< tracking commands flown although older than the watchdog
    double worst_arrival = kNaN;
    std::map<int, int64_t> first_hover_after_fault;  // drone: CLOCK_MONOTONIC ns
  };

  // frozen_ns > 0: the faulted drone's sim was stopped then for good; rows it logs after (the
  // plant catching up when the teardown continues it to stop it) are not its flight.
  Metrics analyse(int faulted, int64_t fault_ns, int64_t frozen_ns = 0) {
    Metrics m;
    std::map<int, std::vector<TruthRow>> truth;
    m.max_age = 0.0;
    for (const auto& entry : fs::directory_iterator(dir_)) {
      const std::string name = entry.path().filename().string();
      if (name.rfind("truth_", 0) == 0) {
        for (const auto& v : readCsv(entry.path())) {
          if (v.size() < 9) continue;
          if (frozen_ns > 0 && static_cast<int>(v[1]) == faulted && v[0] > frozen_ns) continue;
          truth[static_cast<int>(v[1])].push_back(
              {static_cast<int64_t>(v[0]), v[2], v[3], v[4], v[8] != 0.0});
        }
      } else if (name.rfind("cmd_", 0) == 0) {
        for (const auto& v : readCsv(entry.path())) {
          if (v.size() < 7 || static_cast<int>(v[2]) != fleetmpc_msg_MODE_TRACKING) continue;
          ++m.tracking_commands;
          // The state's age when the manager computed the command (its stamp minus the state's):
          // the product's promise. A command that then waited in a stopped simulator's reader is
          // ignored there (applied 0) and counted apart.
          if (std::isfinite(v[5])) m.max_age = std::max(m.max_age, v[5]);
          if (v[6] != 0.0 && std::isfinite(v[4] - v[5]) && v[4] - v[5] > watchdog())
            ++m.applied_too_old;  // it waited in transit longer than the watchdog, and was flown
        }
      }
    }
    for (auto& [id, rows] : truth) {
      std::sort(rows.begin(), rows.end(),
                [](const TruthRow& a, const TruthRow& b) { return a.t < b.t; });
      for (const TruthRow& r : rows) {
        if (fault_ns > 0 && r.t >= fault_ns && r.hovering) {
          m.first_hover_after_fault[id] = r.t;
          break;
        }
      }
    }
    // 10 ms bins from the moment all joined to the end of the flight; a drone's true position
    // is its last logged one (zero-order hold: a killed or stopped sim stays where it was).
    constexpr int64_t kBin = 10'000'000;
    std::map<int, std::size_t> next;
    std::map<int, Vec3> pos;
    m.min_sep = m.min_sep_faulted = std::numeric_limits<double>::infinity();
    for (int64_t t = joined_ns_; t <= end_ns_; t += kBin) {
      for (auto& [id, rows] : truth) {
        std::size_t& k = next[id];
        while (k < rows.size() && rows[k].t <= t) {
          pos[id] = Vec3(rows[k].x, rows[k].y, rows[k].z);
          ++k;
        }
      }
      for (auto a = pos.begin(); a != pos.end(); ++a) {
        for (auto b = std::next(a); b != pos.end(); ++b) {
          const double d = (a->second - b->second).norm();
          if (d < m.min_sep) {
            m.min_sep = d;
            m.min_sep_t = (t - switch_ns_) * 1e-9;
            m.pair_a = a->first;
            m.pair_b = b->first;
          }
          if ((a->first == faulted || b->first == faulted) && d < m.min_sep_faulted)
            m.min_sep_faulted = d;
        }
      }
    }
    if (!std::isfinite(m.min_sep)) m.min_sep = kNaN;
    if (!std::isfinite(m.min_sep_faulted)) m.min_sep_faulted = kNaN;
    m.worst_arrival = 0.0;
    for (int id : ids_) {
      if (pos.count(id) == 0) continue;
      m.worst_arrival = std::max(m.worst_arrival, (pos[id] - goal_[id]).norm());
    }
    return m;
  }

  // First status after t in which the drone is not tracking (another mode, or absent).
  double droneReaction(int id, int64_t t) const {
    for (const StatusRecord& r : records_) {
      if (r.received_ns < t) continue;
      bool tracking = false;
      for (const StatusEntry& e : r.drones) {
        tracking =
            tracking || (static_cast<int>(e.id) == id && e.mode == fleetmpc_msg_MODE_TRACKING);
      }
      if (!tracking) return (r.received_ns - t) * 1e-9;
    }
    return kNaN;
  }

  // Every sim hovering (watchdog flag in the truth log) after t: the time of the last to hover.
  double allHoverReaction(const Metrics& m, int64_t t) const {
    int64_t last = 0;
    for (int id : ids_) {
      const auto it = m.first_hover_after_fault.find(id);
      if (it == m.first_hover_after_fault.end()) return kNaN;
      last = std::max(last, it->second);
    }
    return (last - t) * 1e-9;
  }

  bool eventFor(const char* code, int id, int64_t after) const {
    for (const StatusRecord& r : records_) {
      if (r.received_ns < after) continue;
      for (const auto& [c, d] : r.events) {
        if (c == code && (id < 0 || d == id)) return true;
      }
    }
    return false;
  }

  double stalePlusPeriod() const { return cfg_.service.stale_after + cfg_.controlPeriod(); }
  double watchdog() const { return cfg_.service.watchdog; }

  // The product's requirements, the fault's own checks (extra), the FAULTROW line.
  void verdict(Fault f, const Metrics& m, const std::string& expected, double reaction,
               std::vector<std::pair<bool, std::string>> extra = {}) {
    std::vector<std::pair<bool, std::string>> checks;
    checks.emplace_back(std::isfinite(m.min_sep) && m.min_sep >= kMinSeparation,
                        "min separation " + fmt(m.min_sep) + " m < " + fmt(kMinSeparation) +
                            " m (drones " + std::to_string(m.pair_a) + " and " +
                            std::to_string(m.pair_b) + " at " + fmt(m.min_sep_t, 2) +
                            " s after the switch)");
    checks.emplace_back(m.max_age <= stalePlusPeriod() + 1e-9,
                        "a tracking command computed from a state " + fmt(m.max_age) +
                            " s old (limit stale_after + period = " + fmt(stalePlusPeriod()) +
                            " s)");
    checks.emplace_back(m.tracking_commands > 0, "no tracking command received");
    checks.emplace_back(m.applied_too_old == 0,
                        std::to_string(m.applied_too_old) +
                            " tracking commands flown after waiting longer than the watchdog");
    for (auto& e : extra) checks.push_back(std::move(e));
    bool pass = true;
    for (const auto& [ok, what] : checks) {
      if (ok) continue;
      pass = false;
      ADD_FAILURE() << faultName(f) << " on " << fc_.name << ": " << what;
    }
    std::printf(
        "FAULTROW fault=%s fleet=%s expected=%s reaction_s=%s min_sep=%s min_sep_faulted=%s "
        "max_age=%s verdict=%s\n",
        faultName(f), fc_.name.c_str(), expected.c_str(), fmt(reaction).c_str(),
        fmt(m.min_sep).c_str(), fmt(m.min_sep_faulted).c_str(), fmt(m.max_age).c_str(),
        pass ? "PASS" : "FAIL");
    std::printf(
        "  detail: closest pair %d-%d at %s s after the switch; %ld tracking commands; worst "
        "distance to target at the end %s m; logs in %s\n",
        m.pair_a, m.pair_b, fmt(m.min_sep_t, 2).c_str(), m.tracking_commands,
        fmt(m.worst_arrival).c_str(), dir_.c_str());
    std::fflush(stdout);
  }

  // The common flight: fleet up, all joined, mission, switch. ASSERTs inside.
  void flyToSwitch(const std::vector<std::string>& faulted_prefix = {},
                   const std::vector<std::string>& faulted_env = {}) {
    startFleet(faulted_prefix, faulted_env);
    ASSERT_TRUE(waitAllJoined(40)) << "not every drone joined\n" << serve().log();
    ASSERT_TRUE(startMissionAndWaitSwitch()) << "no swap targets applied\n" << serve().log();
  }

  void runDroneSilent(Fault f) {
    if (skipOutsideCi(f)) GTEST_SKIP() << "not in the CI subset (FLEETMPC_FAULTS_ALL=1 runs it)";
    setDomain(f);
    startPeer();
    ASSERT_NO_FATAL_FAILURE(flyToSwitch());
    sleepUntil(at(2.0));  // near the centre
    const int64_t fault_ns = monotonicNs();
    Process& sim = *sims_[fc_.faulted];
    if (f == Fault::kSimKill) {
      sim.signal(SIGKILL);
    } else {
      sim.signal(SIGSTOP);
      if (f == Fault::kSimStopResume) {
        sleepUntil(fault_ns + 3'000'000'000LL);
        sim.signal(SIGCONT);
      }
    }
    finishFlight();
    const Metrics m =
        analyse(fc_.faulted, fault_ns, f == Fault::kSimStopForever ? fault_ns : int64_t{0});
    const double reaction = droneReaction(fc_.faulted, fault_ns);
    const double limit = cfg_.service.stale_after + 2 * cfg_.controlPeriod();
    verdict(f, m, "hover_stale<=" + fmt(limit, 2) + "s", reaction,
            {{std::isfinite(reaction) && reaction <= limit,
              "no hover/leave of the silent drone within " + fmt(limit) + " s (measured " +
                  fmt(reaction) + " s)"}});
  }

  void runManager(Fault f) {
    if (skipOutsideCi(f)) GTEST_SKIP() << "not in the CI subset (FLEETMPC_FAULTS_ALL=1 runs it)";
    setDomain(f);
    startPeer();
    ASSERT_NO_FATAL_FAILURE(flyToSwitch());
    double outage = 0.0;
    int64_t fault_ns = 0;
    if (f == Fault::kServeKill) {
      sleepUntil(at(1.0));
      fault_ns = monotonicNs();
      serve().signal(SIGKILL);
      sleepUntil(fault_ns + 3'000'000'000LL);
      startServe();
      outage = 3.0;
    } else if (f == Fault::kServeStop1 || f == Fault::kServeStop5) {
      outage = f == Fault::kServeStop1 ? 1.5 : 5.0;
      sleepUntil(at(1.0));
      fault_ns = monotonicNs();
      serve().signal(SIGSTOP);
      sleepUntil(fault_ns + static_cast<int64_t>(outage * 1e9));
      serve().signal(SIGCONT);
    } else {  // kServeRestart
      sleepUntil(at(1.5));
      fault_ns = monotonicNs();
      serve().stop();
      startServe();
    }
    finishFlight(outage);
    const Metrics m = analyse(-1, fault_ns);
    const double reaction = allHoverReaction(m, fault_ns);
    if (f == Fault::kServeRestart) {
      verdict(f, m, "-", reaction);
      return;
    }
    const double limit = cfg_.service.watchdog + 0.1;
    verdict(f, m, "sims_hover<=" + fmt(limit, 2) + "s", reaction,
            {{std::isfinite(reaction) && reaction <= limit,
              "not every sim hovered within watchdog + 0.1 s = " + fmt(limit) + " s (measured " +
                  fmt(reaction) + " s)"}});
  }

  FleetCase fc_;
  fs::path dir_;
  std::string fleet_path_;
  FleetConfig cfg_;
  std::vector<int> ids_;
  std::map<int, Vec3> start_, goal_;
  int domain_ = 0;
  dds_entity_t domain_handle_ = 0;
  std::vector<std::string> env_;  // Cyclone config for every child (empty: loopback)
  std::string netns_, veth_root_;
  std::unique_ptr<Peer> peer_;
  std::unique_ptr<Collector> collector_;
  std::vector<std::unique_ptr<Process>> serves_, others_;
  std::map<int, std::unique_ptr<Process>> sims_;
  std::map<int, int> sim_instances_;
  std::unique_ptr<Process> mission_;
  int64_t joined_ns_ = 0, switch_ns_ = 0, end_ns_ = 0;
  std::vector<StatusRecord> records_;
};

}  // namespace

// --- A drone falls silent mid-swap: it must stay an obstacle the others keep clear of. ---

TEST_P(Faults, SimSigstopResumedAfter3s) {
  runDroneSilent(Fault::kSimStopResume);
}
TEST_P(Faults, SimSigstopNeverResumed) {
  runDroneSilent(Fault::kSimStopForever);
}
TEST_P(Faults, SimKill9) {
  runDroneSilent(Fault::kSimKill);
}

// The faulted drone's sim in its own network namespace, joined to the root namespace by a veth
// pair (10.251.x.0/30); Cyclone on the veth ends, discovery by unicast peers; the cut is
// `ip link set ... down` in the namespace.
TEST_P(Faults, DroneLinkCut) {
  const Fault f = Fault::kLinkCut;
  if (skipOutsideCi(f)) GTEST_SKIP() << "not in the CI subset (FLEETMPC_FAULTS_ALL=1 runs it)";
  if (geteuid() != 0) GTEST_SKIP() << "needs root (ip netns, veth)";
  setDomain(f);
  const std::string x = std::to_string(domain_ - 100);
  netns_ = "fmpcft" + std::to_string(domain_);
  veth_root_ = "fvr" + std::to_string(domain_);
  const std::string veth_ns = "fvn" + std::to_string(domain_);
  const std::string root_ip = "10.251." + x + ".1", ns_ip = "10.251." + x + ".2";
  shell("ip netns del " + netns_);
  shell("ip link del " + veth_root_);
  if (shell("ip netns add " + netns_) != 0) {
    netns_.clear();
    GTEST_SKIP() << "ip netns unavailable (ip netns add failed)";
  }
  const bool ok =
      shell("ip link add " + veth_root_ + " type veth peer name " + veth_ns) == 0 &&
      shell("ip link set " + veth_ns + " netns " + netns_) == 0 &&
      shell("ip addr add " + root_ip + "/30 dev " + veth_root_) == 0 &&
      shell("ip link set " + veth_root_ + " up") == 0 &&
      shell("ip netns exec " + netns_ + " ip addr add " + ns_ip + "/30 dev " + veth_ns) == 0 &&
      shell("ip netns exec " + netns_ + " ip link set " + veth_ns + " up") == 0 &&
      shell("ip netns exec " + netns_ + " ip link set lo up") == 0;
  if (!ok) GTEST_SKIP() << "could not make the veth pair into the namespace";
  const std::string root_cfg = writeFile("cyclone_root.xml", vethXml(root_ip, ns_ip));
  const std::string ns_cfg = writeFile("cyclone_ns.xml", vethXml(ns_ip, root_ip));
  env_ = {"CYCLONEDDS_URI=file://" + root_cfg};
  startPeer(vethXml(root_ip, ns_ip));
  ASSERT_NO_FATAL_FAILURE(
      flyToSwitch({"ip", "netns", "exec", netns_}, {"CYCLONEDDS_URI=file://" + ns_cfg}));
  sleepUntil(at(2.0));
  const int64_t fault_ns = monotonicNs();
  ASSERT_EQ(shell("ip netns exec " + netns_ + " ip link set " + veth_ns + " down"), 0);
  finishFlight();
  const Metrics m = analyse(fc_.faulted, fault_ns);
  const double reaction = droneReaction(fc_.faulted, fault_ns);
  const double limit = cfg_.service.stale_after + 2 * cfg_.controlPeriod();
  verdict(f, m, "hover_stale<=" + fmt(limit, 2) + "s", reaction,
          {{std::isfinite(reaction) && reaction <= limit,
            "no hover/leave of the cut-off drone within " + fmt(limit) + " s (measured " +
                fmt(reaction) + " s)"}});
}

// --- The manager fails: every drone must brake and keep apart while it is gone. ---

TEST_P(Faults, ServeKill9RestartedAfter3s) {
  runManager(Fault::kServeKill);
}
TEST_P(Faults, ServeSigstop1500ms) {
  runManager(Fault::kServeStop1);
}
TEST_P(Faults, ServeSigstop5s) {
  runManager(Fault::kServeStop5);
}
TEST_P(Faults, ServeRestartedMidFlight) {
  runManager(Fault::kServeRestart);
}

// --- Safe already (keep it so). ---

// NaN/Inf state samples for the faulted drone's id from a writer of the test at ~10 kHz from the
// fault to the end: every command the test sees is finite.
TEST_P(Faults, NaNInfStatesInjected) {
  const Fault f = Fault::kNaNStates;
  if (skipOutsideCi(f)) GTEST_SKIP() << "not in the CI subset (FLEETMPC_FAULTS_ALL=1 runs it)";
  setDomain(f);
  startPeer();
  Entity writer = makeStateEndpoint(peer_->topics.participant, peer_->topics.state, Role::kWriter);
  ASSERT_NO_FATAL_FAILURE(flyToSwitch());
  sleepUntil(at(1.5));
  const int64_t fault_ns = monotonicNs();
  long written = 0;
  const double bad[] = {kNaN, std::numeric_limits<double>::infinity(),
                        -std::numeric_limits<double>::infinity()};
  while (monotonicNs() < at(fc_.flight_s - 1.0)) {
    fleetmpc_msg_DroneState s{};
    s.drone_id = static_cast<uint32_t>(fc_.faulted);
    s.seq = static_cast<uint64_t>(written + 1);
    s.stamp_ns = wallNs();
    s.x = s.y = 0.0;
    s.z = 1.0;
    const double v = bad[written % 3];
    switch (written % 4) {
      case 0:
        s.x = v;
        break;
      case 1:
        s.vx = v;
        break;
      case 2:
        s.z = v;
        break;
      default:
        s.psi = v;
        break;
    }
    dds_write(writer, &s);
    ++written;
    std::this_thread::sleep_for(std::chrono::microseconds(100));
  }
  finishFlight();
  const Metrics m = analyse(fc_.faulted, fault_ns);
  std::printf("  %ld bad samples written; %ld commands seen by the test, %ld non-finite\n", written,
              collector_->commands(), collector_->nonFiniteCommands());
  verdict(f, m, "all_commands_finite", kNaN,
          {{collector_->nonFiniteCommands() == 0,
            std::to_string(collector_->nonFiniteCommands()) + " non-finite commands"},
           {collector_->commands() > 0, "the test saw no command"}});
}

// A 200 ms silence of one drone (its sim SIGSTOPped 0.2 s; stale_after 0.3 s): no false alarm,
// the drone stays tracking in every status.
TEST_P(Faults, SimBurst200msNoFalseAlarm) {
  const Fault f = Fault::kSimBurst;
  if (skipOutsideCi(f)) GTEST_SKIP() << "not in the CI subset (FLEETMPC_FAULTS_ALL=1 runs it)";
  setDomain(f);
  startPeer();
  ASSERT_NO_FATAL_FAILURE(flyToSwitch());
  sleepUntil(at(2.0));
  const int64_t fault_ns = monotonicNs();
  Process& sim = *sims_[fc_.faulted];
  sim.signal(SIGSTOP);
  sleepUntil(fault_ns + 200'000'000);
  sim.signal(SIGCONT);
  finishFlight();
  const Metrics m = analyse(fc_.faulted, fault_ns);
  const double reaction = droneReaction(fc_.faulted, fault_ns);
  const bool stale = eventFor("stale", fc_.faulted, joined_ns_);
  verdict(f, m, "no_stale", reaction,
          {{!std::isfinite(reaction),
            "the drone left tracking " + fmt(reaction) + " s after a 0.2 s silence (false alarm)"},
           {!stale, "stale event for a 0.2 s silence"}});
}

// A drone's sim killed and relaunched (before the swap, in hover, so that the relaunched plant
// starting at its configured position is not a teleport into the crossing): readmitted (tracking
// in a FleetStatus) within 1 s of the relaunch; then the swap is flown with it.
TEST_P(Faults, SimRestartReadmitted) {
  const Fault f = Fault::kSimReadmit;
  if (skipOutsideCi(f)) GTEST_SKIP() << "not in the CI subset (FLEETMPC_FAULTS_ALL=1 runs it)";
  setDomain(f);
  startPeer();
  startFleet();
  ASSERT_TRUE(waitAllJoined(40)) << serve().log();
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  const int64_t fault_ns = monotonicNs();
  sims_[fc_.faulted]->signal(SIGKILL);
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  const int64_t relaunch_ns = startSim(fc_.faulted).startedNs();
  double readmit = kNaN;
  const int64_t give_up = relaunch_ns + 10'000'000'000LL;
  while (!std::isfinite(readmit) && monotonicNs() < give_up) {
    for (const StatusRecord& r : collector_->records()) {
      if (r.received_ns < relaunch_ns) continue;
      for (const StatusEntry& e : r.drones) {
        if (static_cast<int>(e.id) == fc_.faulted && e.mode == fleetmpc_msg_MODE_TRACKING) {
          readmit = (r.received_ns - relaunch_ns) * 1e-9;
        }
      }
      if (std::isfinite(readmit)) break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_TRUE(startMissionAndWaitSwitch()) << serve().log();
  finishFlight();
  const Metrics m = analyse(fc_.faulted, fault_ns);
  verdict(f, m, "readmit<1s", readmit,
          {{std::isfinite(readmit) && readmit < 1.0,
            "readmitted " + fmt(readmit) + " s after the relaunch (limit 1 s)"}});
}

// 20 % of all datagrams of serve, sims and mission dropped (Cyclone Internal/Test/XmitLossiness,
// per mille): every drone arrives (0.1 m), min separation holds, no drone is reported stale or
// lost.
TEST_P(Faults, Loss20Percent) {
  const Fault f = Fault::kLoss20;
  if (skipOutsideCi(f)) GTEST_SKIP() << "not in the CI subset (FLEETMPC_FAULTS_ALL=1 runs it)";
  setDomain(f);
  const std::string lossy = writeFile(
      "cyclone_loss20.xml", loopbackXml("<Test><XmitLossiness>200</XmitLossiness></Test>"));
  env_ = {"CYCLONEDDS_URI=file://" + lossy};
  startPeer();
  ASSERT_NO_FATAL_FAILURE(flyToSwitch());
  finishFlight();
  const Metrics m = analyse(-1, 0);
  const bool lost = eventFor("stale", -1, joined_ns_) || eventFor("leave", -1, joined_ns_);
  // The loss is real: the manager counts the states it never got (about 20 % of 100 Hz).
  uint32_t gaps = 0;
  for (const StatusRecord& r : records_) {
    for (const StatusEntry& e : r.drones) gaps = std::max(gaps, e.seq_gaps);
  }
  std::printf("  most states missing of one drone: %u\n", gaps);
  verdict(f, m, "no_lost", kNaN,
          {{m.worst_arrival < 0.1, "a drone " + fmt(m.worst_arrival) + " m from its target"},
           {!lost, "a stale or leave event under 20 % loss"},
           {gaps > 100, "no loss seen (seq gaps " + std::to_string(gaps) + "): XmitLossiness?"}});
}

// Two busy loops (one per core of CI's machine), not niced, beside the whole flight.
TEST_P(Faults, CpuStarvation) {
  const Fault f = Fault::kCpuStarvation;
  if (skipOutsideCi(f)) GTEST_SKIP() << "not in the CI subset (FLEETMPC_FAULTS_ALL=1 runs it)";
  setDomain(f);
  startPeer();
  startFleet();
  ASSERT_TRUE(waitAllJoined(40)) << serve().log();
  for (int k = 0; k < 2; ++k) {
    others_.push_back(
        std::make_unique<Process>(std::vector<std::string>{"/bin/sh", "-c", "while :; do :; done"},
                                  (dir_ / ("busy_" + std::to_string(k) + ".log")).string()));
  }
  ASSERT_TRUE(startMissionAndWaitSwitch()) << serve().log();
  finishFlight();
  others_.clear();
  const Metrics m = analyse(-1, 0);
  verdict(f, m, "-", kNaN);
}

// No fault: the same flight as every test's, the reference for the rows above.
TEST_P(Faults, NoFaultControlFlight) {
  const Fault f = Fault::kNone;
  if (skipOutsideCi(f)) GTEST_SKIP() << "not in the CI subset (FLEETMPC_FAULTS_ALL=1 runs it)";
  setDomain(f);
  startPeer();
  ASSERT_NO_FATAL_FAILURE(flyToSwitch());
  finishFlight();
  const Metrics m = analyse(-1, 0);
  const bool events = eventFor("stale", -1, joined_ns_) || eventFor("leave", -1, joined_ns_);
  verdict(f, m, "-", kNaN,
          {{m.worst_arrival < 0.1, "a drone " + fmt(m.worst_arrival) + " m from its target"},
           {!events, "a stale or leave event without a fault"}});
}

INSTANTIATE_TEST_SUITE_P(Fleets, Faults, ::testing::Values(kSwap4, kCircle8),
                         [](const ::testing::TestParamInfo<FleetCase>& i) { return i.param.name; });
