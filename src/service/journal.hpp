#pragma once
// The fleet manager's target journal: the active targets and the scheduled mission steps of every
// drone, written atomically (temp file, fsync, rename, fsync of the folder) by a writer thread
// and read back when `serve` starts, so that a restart loses no confirmed target.
//
// File format (YAML, first line the version):
//   fleetmpc-journal: 1
//   drones:
//     - id: 3
//       target: [x, y, z, psi, vx, vy]          # the current target, when a client set it
//       pending:                                # scheduled steps, start on the fleet clock [ns]
//         - {start_ns: 1765000000000000000, state: [x, y, z, psi, vx, vy]}
#include <array>
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "fleetmpc/core/types.hpp"
#include "service_config.hpp"

namespace fleetmpc::service {

constexpr int kJournalVersion = 1;
constexpr int kJournalMaxDrones = 64;  ///< FleetStatus.drones bound

struct JournalStep {
  int64_t start_ns = 0;  ///< fleet clock; 0: at once
  Vec6 state = Vec6::Zero();
};
struct JournalDrone {
  int id = 0;
  bool has_target = false;  ///< `target` came from a client (not the hold-where-joined default)
  Vec6 target = Vec6::Zero();
  std::vector<JournalStep> pending;  ///< increasing start, at most kMaxMissionSteps
};
struct Journal {
  std::vector<JournalDrone> drones;
};

/// The journal text (the format above; doubles printed so that they read back bit-identical).
std::string formatJournal(const Journal& j);
/// Parses journal text. A foreign file (no or another version line), bad YAML, a missing or
/// malformed field, a non-finite value, a duplicate drone or steps out of order throw
/// ConfigError("SOURCE: journal: fault").
Journal parseJournal(const std::string& text, const std::string& source);
/// Reads the journal at `path`. No file: false (a first start). Unreadable or corrupt: throws
/// ConfigError naming the file and the fault.
bool loadJournal(const std::string& path, Journal* out);
/// Writes `text` to `path` atomically: PATH.tmp, fsync, rename, fsync of the folder (created when
/// missing). Returns false with the fault in *error.
bool writeFileAtomically(const std::string& path, const std::string& text, std::string* error);
/// ${XDG_STATE_HOME:-$HOME/.local/state}/fleetmpc/manager-<domain>-<manager_id>.journal.
std::string defaultJournalPath(int domain_id, int manager_id);

/// What the manager resumes from a journal at fleet-clock time now_ns (INT64_MIN: nothing is due
/// yet, e.g. lock-step before the first update): steps already due applied (the latest due one
/// becomes the current target), later ones kept. Entries for drones not in `configured_ids` are
/// dropped with a warning each.
struct JournalResume {
  Journal journal;  ///< configured drones only, due steps applied
  int targets = 0, steps = 0;
  std::vector<std::string> warnings;
};
JournalResume resumeJournal(const Journal& j, const std::vector<int>& configured_ids,
                            int64_t now_ns);

/// A fixed-size copy of the journaled state, handed to the writer thread without allocation.
struct JournalSnapshot {
  struct Drone {
    int id = 0;
    bool has_target = false;
    Vec6 target = Vec6::Zero();
    int n_pending = 0;
    std::array<JournalStep, kMaxMissionSteps> pending{};
  };
  int n = 0;
  std::array<Drone, kJournalMaxDrones> drones{};
  Journal toJournal() const;
};

/// The writer thread. submit() copies a snapshot under a mutex and wakes the thread (no
/// allocation); the thread writes the newest snapshot it finds (older ones it skipped are
/// covered by it). A submitted generation g is durable once okGeneration() >= g; when
/// doneGeneration() >= g > okGeneration() its write failed (printed on stderr).
class JournalWriter {
 public:
  explicit JournalWriter(std::string path);
  ~JournalWriter();  ///< writes what was submitted, then stops
  JournalWriter(const JournalWriter&) = delete;
  JournalWriter& operator=(const JournalWriter&) = delete;
  uint64_t submit(const JournalSnapshot& s);
  uint64_t doneGeneration() const { return done_gen_.load(); }
  uint64_t okGeneration() const { return ok_gen_.load(); }
  const std::string& path() const { return path_; }

 private:
  void loop();
  std::string path_;
  std::mutex mutex_;
  std::condition_variable cv_;
  std::unique_ptr<JournalSnapshot> shared_, own_;
  uint64_t submitted_gen_ = 0;  // under mutex_
  bool stop_ = false;           // under mutex_
  std::atomic<uint64_t> done_gen_{0}, ok_gen_{0};
  std::thread thread_;
};

}  // namespace fleetmpc::service
