#pragma once
// Helpers of the end-to-end tests (test_service_e2e.cpp, test_faults.cpp, test_security.cpp): real
// `fleetmpc` processes and a DDS participant of the test itself. One test executable includes this
// once.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "dds_support.hpp"

namespace fleetmpc::e2e {

using service::Entity;
using service::FleetTopics;
using service::monotonicNs;

inline const std::string kCli = FLEETMPC_CLI;
inline const std::string kConfig = FLEETMPC_CONFIG_DIR;

// Every process of the test binary (and its children) talks loopback only, unless a test gives a
// child another Cyclone configuration (Process's env).
static const bool kLoopback = [] {
  setenv("CYCLONEDDS_URI", ("file://" + kConfig + "/cyclonedds-loopback.xml").c_str(), 1);
  return true;
}();

// A child process with stdout and stderr in a log file. args[0] is a path or a name on PATH; env
// entries "NAME=value" are set in the child only.
class Process {
 public:
  Process(const std::vector<std::string>& args, const std::string& log,
          const std::vector<std::string>& env = {})
      : log_(log) {
    started_ns_ = monotonicNs();
    pid_ = fork();
    if (pid_ == 0) {
      const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      dup2(fd, 1);
      dup2(fd, 2);
      for (const std::string& e : env) putenv(const_cast<char*>(e.c_str()));
      std::vector<char*> argv;
      for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
      argv.push_back(nullptr);
      execvp(argv[0], argv.data());
      _exit(127);
    }
  }
  Process(const Process&) = delete;
  Process& operator=(const Process&) = delete;
  ~Process() { stop(); }
  /// Waits up to timeout_s for the exit; returns the exit code, or -1 on timeout.
  int wait(double timeout_s) {
    if (done_) return code_;
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    while (std::chrono::steady_clock::now() < end) {
      int st = 0;
      if (waitpid(pid_, &st, WNOHANG) == pid_) {
        done_ = true;
        code_ = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
        return code_;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return -1;
  }
  /// SIGTERM, then SIGKILL if it does not stop within 5 s. A stopped process is continued first.
  int stop() {
    if (done_ || pid_ <= 0) return code_;
    kill(pid_, SIGTERM);
    kill(pid_, SIGCONT);
    if (wait(5.0) == -1) {
      kill(pid_, SIGKILL);
      wait(5.0);
    }
    return code_;
  }
  void signal(int sig) { kill(pid_, sig); }
  pid_t pid() const { return pid_; }
  int64_t startedNs() const { return started_ns_; }  ///< CLOCK_MONOTONIC at the fork
  std::string log() const {
    std::ifstream in(log_);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  }

 private:
  std::string log_;
  pid_t pid_ = -1;
  int64_t started_ns_ = 0;
  bool done_ = false;
  int code_ = -1;
};

// `fleetmpc serve` + `fleetmpc mocap` + one `fleetmpc bridge ...` (bridge_args: from "bridge" on,
// with its --config and --domain) on `domain` with `fleet`: the bridge tests' closed loop, started
// in the order a user starts it (the manager and the state source before the bridge, whose
// --land-after counts from its start). Logs serve.log, mocap.log and bridge.log in `dir`; the
// processes stop with it.
struct BridgedFleet {
  BridgedFleet(const std::string& fleet, const std::string& domain,
               std::vector<std::string> bridge_args, const std::string& dir, int duration_s)
      : serve({kCli, "serve", "--config", fleet, "--domain", domain, "--duration",
               std::to_string(duration_s), "--no-journal"},
              dir + "/serve.log"),
        mocap({kCli, "mocap", "--config", fleet, "--domain", domain, "--duration",
               std::to_string(duration_s)},
              dir + "/mocap.log"),
        bridge(withCli(std::move(bridge_args)), dir + "/bridge.log") {}
  Process serve, mocap, bridge;

 private:
  static std::vector<std::string> withCli(std::vector<std::string> a) {
    a.insert(a.begin(), kCli);
    return a;
  }
};

// A participant of the test itself on the test's domain.
struct Peer {
  // The status reader exists from the start: status is volatile, so a reader created later would
  // miss the events of the updates before it matched.
  explicit Peer(int domain)
      : topics(domain, service::TopicNames{}),
        status_reader(service::makeStatusEndpoint(topics.participant, topics.status,
                                                  service::Role::kReader, true)) {}
  FleetTopics topics;
  Entity status_reader;
  // Waits for a FleetStatus satisfying pred, up to timeout_s. Takes one sample at a time, so that
  // the statuses after the match stay in the reader for whoever reads next.
  template <class Pred>
  bool waitForStatus(Pred pred, double timeout_s) {
    const int64_t end = monotonicNs() + static_cast<int64_t>(timeout_s * 1e9);
    while (monotonicNs() < end) {
      void* samples[1] = {nullptr};
      dds_sample_info_t infos[1];
      const int n = dds_take(status_reader, samples, infos, 1, 1);
      if (n <= 0) {
        dds_sleepfor(DDS_MSECS(20));
        continue;
      }
      const bool found =
          infos[0].valid_data && pred(*static_cast<const fleetmpc_msg_FleetStatus*>(samples[0]));
      dds_return_loan(status_reader, samples, n);
      if (found) return true;
    }
    return false;
  }
};

inline bool hasEvent(const fleetmpc_msg_FleetStatus& st, const char* code, int64_t drone) {
  for (uint32_t i = 0; i < st.events._length; ++i) {
    if (std::string(st.events._buffer[i].code) == code && st.events._buffer[i].drone_id == drone)
      return true;
  }
  return false;
}

inline const fleetmpc_msg_DroneStatusEntry* entryFor(const fleetmpc_msg_FleetStatus& st,
                                                     uint32_t id) {
  for (uint32_t i = 0; i < st.drones._length; ++i) {
    if (st.drones._buffer[i].drone_id == id) return &st.drones._buffer[i];
  }
  return nullptr;
}

struct Row {
  double x, y, z;
  double ref_x, ref_y, ref_z;
};
// trajectory.csv rows keyed by (update time in ms, drone).
inline std::map<std::pair<long, int>, Row> readTrajectory(const std::string& csv) {
  std::map<std::pair<long, int>, Row> rows;
  std::ifstream in(csv);
  std::string line;
  std::getline(in, line);
  while (std::getline(in, line)) {
    std::vector<double> v;
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) v.push_back(std::stod(cell));
    if (v.size() < 16) continue;
    rows[{std::lround(v[0] * 1000), static_cast<int>(v[1])}] = {v[2],  v[3],  v[4],
                                                                v[12], v[13], v[14]};
  }
  return rows;
}

// A recorded flight: the closest approach of two drones over the updates, and each drone's last
// row.
struct FlightSummary {
  double min_separation = 1e9;
  std::map<int, Row> last;
};
inline FlightSummary summarizeFlight(const std::map<std::pair<long, int>, Row>& rows) {
  FlightSummary f;
  std::map<long, std::vector<Row>> by_time;
  for (const auto& [key, r] : rows) {
    by_time[key.first].push_back(r);
    f.last[key.second] = r;
  }
  for (const auto& [t, rs] : by_time) {
    for (std::size_t i = 0; i < rs.size(); ++i) {
      for (std::size_t j = i + 1; j < rs.size(); ++j) {
        f.min_separation = std::min(
            f.min_separation, std::hypot(rs[i].x - rs[j].x, rs[i].y - rs[j].y, rs[i].z - rs[j].z));
      }
    }
  }
  return f;
}

}  // namespace fleetmpc::e2e
