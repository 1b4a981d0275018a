#pragma once
// `serve`'s global paths (issue 18): planned on a worker thread so that a new target never
// delays a control update; the manager posts a request per drone slot and collects the path at a
// later update (the drone holds meanwhile).
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include "fleetmpc/mapping/path_planner.hpp"

namespace fleetmpc::service {

class PathWorker {
 public:
  /// One request and one result per slot; the thread starts here and stops in the destructor.
  /// max_blockers: the most blockers one request may carry (reserved here).
  PathWorker(std::shared_ptr<const PathPlanner> planner, int slots, int max_blockers = 0);
  ~PathWorker();
  PathWorker(const PathWorker&) = delete;
  PathWorker& operator=(const PathWorker&) = delete;

  /// Asks for a path of slot from `from` to `to`, replacing a request of that slot not yet
  /// started; returns its generation. The path keeps out of the n blockers too (other drones
  /// parked on the way; at most max_blockers are taken). No allocation.
  uint64_t request(int slot, const Vec3& from, const Vec3& to,
                   const PathBlocker* blockers = nullptr, int n = 0);
  /// Asks for a place to wait off another drone's way and a path there (the right of way in a
  /// mutual stall, StallReplan): PathPlanner::waitPoint(from, line, avoid, away, radius), then
  /// the path from `from` to it round the blockers; its last point is the wait point. Refused
  /// (ok false) when there is no such point or no path. The line is cut to kMaxLine points.
  /// No allocation.
  uint64_t requestWait(int slot, const Vec3& from, const Vec3* line, int n_line, const Vec3& avoid,
                       double away, double radius, const PathBlocker* blockers, int n);
  static constexpr int kMaxLine = 512;
  /// The path of slot's latest request when it is ready: swaps it into *path (no allocation on
  /// this side when *path has the capacity), sets *ok (false: refused mid-flight) and *seconds.
  bool take(int slot, uint64_t gen, std::vector<Vec3>* path, bool* ok, double* seconds);

 private:
  void loop();
  struct Slot {
    bool pending = false, ready = false, ok = false;
    uint64_t gen = 0, done_gen = 0;
    Vec3 from = Vec3::Zero(), to = Vec3::Zero();
    std::vector<PathBlocker> blockers;
    bool wait = false;  ///< a requestWait
    std::vector<Vec3> line;
    Vec3 avoid = Vec3::Zero();
    double away = 0.0, radius = 0.0;
    std::vector<Vec3> path;
    double seconds = 0.0;
  };
  Slot& beginRequest(int slot, const Vec3& from, const PathBlocker* blockers, int n, uint64_t* gen);
  std::shared_ptr<const PathPlanner> planner_;
  std::mutex mutex_;
  std::condition_variable wake_;
  std::vector<Slot> slots_;
  std::size_t max_blockers_ = 0;
  bool stop_ = false;
  std::thread thread_;  // last: starts after everything it uses
};

}  // namespace fleetmpc::service
