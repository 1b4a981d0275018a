#include "path_worker.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <utility>

namespace fleetmpc::service {

PathWorker::PathWorker(std::shared_ptr<const PathPlanner> planner, int slots, int max_blockers)
    : planner_(std::move(planner)),
      slots_(static_cast<std::size_t>(slots)),
      max_blockers_(static_cast<std::size_t>(std::max(0, max_blockers))) {
  for (Slot& s : slots_) {
    s.path.reserve(256);
    s.line.reserve(kMaxLine);
    s.blockers.reserve(max_blockers_);
  }
  thread_ = std::thread([this] { loop(); });
}

PathWorker::~PathWorker() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  thread_.join();
}

// Under the lock: a new generation of slot's request from `from` with these blockers (the
// worker never sees a request half written).
PathWorker::Slot& PathWorker::beginRequest(int slot, const Vec3& from, const PathBlocker* blockers,
                                           int n, uint64_t* gen) {
  Slot& s = slots_[slot];
  *gen = ++s.gen;
  s.pending = true;
  s.ready = false;
  s.from = s.to = from;
  s.blockers.clear();
  for (int k = 0; k < n && s.blockers.size() < max_blockers_; ++k)
    s.blockers.push_back(blockers[k]);
  return s;
}

uint64_t PathWorker::request(int slot, const Vec3& from, const Vec3& to,
                             const PathBlocker* blockers, int n) {
  uint64_t gen;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    Slot& s = beginRequest(slot, from, blockers, n, &gen);
    s.to = to;
    s.wait = false;
  }
  wake_.notify_one();
  return gen;
}

uint64_t PathWorker::requestWait(int slot, const Vec3& from, const Vec3* line, int n_line,
                                 const Vec3& avoid, double away, double radius,
                                 const PathBlocker* blockers, int n) {
  uint64_t gen;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    Slot& s = beginRequest(slot, from, blockers, n, &gen);
    s.wait = true;
    s.line.clear();
    for (int k = 0; k < n_line && k < kMaxLine; ++k) s.line.push_back(line[k]);
    s.avoid = avoid;
    s.away = away;
    s.radius = radius;
  }
  wake_.notify_one();
  return gen;
}

bool PathWorker::take(int slot, uint64_t gen, std::vector<Vec3>* path, bool* ok, double* seconds) {
  std::lock_guard<std::mutex> lock(mutex_);
  Slot& s = slots_[slot];
  if (!s.ready || s.done_gen != gen) return false;
  s.ready = false;
  std::swap(s.path, *path);
  *ok = s.ok;
  *seconds = s.seconds;
  return true;
}

void PathWorker::loop() {
  PathSearchScratch scratch;
  std::vector<Vec3> path;
  std::vector<PathBlocker> blockers;
  blockers.reserve(max_blockers_);
  std::vector<Vec3> line;
  line.reserve(kMaxLine);
  std::unique_lock<std::mutex> lock(mutex_);
  for (;;) {
    int next = -1;
    for (std::size_t i = 0; i < slots_.size() && next < 0; ++i) {
      if (slots_[i].pending) next = static_cast<int>(i);
    }
    if (stop_) return;
    if (next < 0) {
      wake_.wait(lock);
      continue;
    }
    Slot& s = slots_[next];
    s.pending = false;
    const uint64_t gen = s.gen;
    const Vec3 from = s.from;
    Vec3 to = s.to;
    blockers.assign(s.blockers.begin(), s.blockers.end());
    const bool wait = s.wait;
    line.assign(s.line.begin(), s.line.end());
    const Vec3 avoid = s.avoid;
    const double away = s.away, radius = s.radius;
    lock.unlock();
    PlanStats stats;
    bool ok = true;
    // Nothing thrown here may end the thread (and serve with it, mid-flight): a search that
    // fails (out of memory) is a refusal, the drone holds.
    try {
      if (wait) {
        const auto t0 = std::chrono::steady_clock::now();
        ok = planner_->waitPoint(from, line.data(), static_cast<int>(line.size()), avoid, away,
                                 radius, &to);
        stats.seconds =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        path.clear();
      }
      if (ok) {
        const double search = stats.seconds;
        ok = planner_->plan(from, to, blockers, &scratch, &path, &stats);
        stats.seconds += search;
      }
    } catch (const std::exception& e) {
      std::fprintf(stderr, "[serve] path worker: the search failed (%s): no path\n", e.what());
      path.clear();
      ok = false;
    }
    lock.lock();
    if (s.gen != gen) continue;  // a newer request replaced it while it was planned
    std::swap(s.path, path);
    s.ok = ok;
    s.seconds = stats.seconds;
    s.done_gen = gen;
    s.ready = true;
  }
}

}  // namespace fleetmpc::service
