#pragma once
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <thread>
#include <vector>

namespace fleetmpc {

/// The solver's workers (SolverSettings::threads): created once with the solver, parked between
/// updates. run() hands one job to every thread (the caller is thread 0) and returns when all have
/// finished; barrier() separates a job's phases. Waits spin briefly (a roll-out's phase of a large
/// fleet takes microseconds) and then block on a condition variable, so that an idle solver keeps
/// no core busy. Neither run() nor barrier() allocates.
class ThreadPool {
 public:
  using Job = void (*)(void* context, int thread);
  /// threads >= 2: threads - 1 workers are started here.
  explicit ThreadPool(int threads);
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;
  int threads() const { return threads_; }
  /// job(context, t) on every thread t in [0, threads), the caller as thread 0.
  void run(Job job, void* context);
  /// All threads of the running job wait here for each other.
  void barrier();

 private:
  void worker(int thread);
  /// Spins, then blocks, until `word` differs from `seen`.
  void waitChange(const std::atomic<std::uint64_t>& word, std::uint64_t seen);
  void wakeAll();
  const int threads_;
  std::vector<std::thread> workers_;
  Job job_ = nullptr;
  void* context_ = nullptr;
  std::atomic<std::uint64_t> job_generation_{0};
  std::atomic<int> barrier_count_{0};
  std::atomic<std::uint64_t> barrier_generation_{0};
  std::atomic<int> done_count_{0};
  std::atomic<std::uint64_t> done_generation_{0};
  std::atomic<bool> stop_{false};
  std::atomic<int> sleepers_{0};
  std::mutex mutex_;
  std::condition_variable wake_;
};

}  // namespace fleetmpc
