#pragma once
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <thread>
#include <vector>

namespace fleetmpc {

/// The solver's workers (SolverSettings::threads): created once with the solver, parked between
/// updates. post() wakes them for a job. Their wait spins briefly (the serial work between two
/// roll-outs takes microseconds) and then blocks on a condition variable, so that an idle solver
/// keeps no core busy; with periodic bursts (markBurst) they wake themselves shortly before the
/// next and spin through it. post() and markBurst() do not allocate.
class ThreadPool {
 public:
  using Job = void (*)(void* context, int thread);
  /// threads >= 2: threads - 1 workers are started here.
  explicit ThreadPool(int threads);
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;
  int threads() const { return threads_; }
  /// Wakes the workers to run job(context, t), t in [1, threads), and returns at once: the job
  /// itself must make late workers harmless (CmscgmresSolver::workOnPass). job and context must
  /// stay the same for the pool's life.
  void post(Job job, void* context);
  /// A burst of posts (a solver update) starts: parked workers wake themselves shortly before the
  /// next one, expected after the interval between the last two, and spin through it.
  void markBurst();

 private:
  using Clock = std::chrono::steady_clock;
  void worker(int thread);
  /// Spins, then blocks, until `word` differs from `seen`.
  void waitChange(const std::atomic<std::uint64_t>& word, std::uint64_t seen);
  /// Whether `word` changed from `seen` before `until` (spinning).
  bool spinUntil(const std::atomic<std::uint64_t>& word, std::uint64_t seen,
                 Clock::time_point until);
  /// Blocks until `word` changes or `until` (null: no limit) passes; whether it changed.
  bool sleepUntil(const std::atomic<std::uint64_t>& word, std::uint64_t seen,
                  const Clock::time_point* until);
  void wakeAll();
  const int threads_;
  std::vector<std::thread> workers_;
  Job job_ = nullptr;
  void* context_ = nullptr;
  std::atomic<std::uint64_t> job_generation_{0};
  std::atomic<bool> stop_{false};
  std::atomic<int> sleepers_{0};
  /// markBurst's last time and the interval before it (steady_clock ticks; 0: none yet).
  std::atomic<std::int64_t> last_burst_{0}, burst_interval_{0};
  std::mutex mutex_;
  std::condition_variable wake_;
};

}  // namespace fleetmpc
