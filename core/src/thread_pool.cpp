#include "fleetmpc/core/thread_pool.hpp"

#include <chrono>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif

namespace fleetmpc {
namespace {

inline void cpuRelax() {
#if defined(__x86_64__) || defined(__i386__)
  _mm_pause();
#endif
}

// A wait spins this long before it blocks: longer than the serial GMRES work between two
// roll-outs of a large fleet and than a roll-out's phase (a blocked thread's wake-up costs tens of
// microseconds idle, milliseconds on a loaded machine), far shorter than the sampling period
// between updates, after which the threads are parked.
constexpr auto kSpinTime = std::chrono::microseconds(500);

}  // namespace

ThreadPool::ThreadPool(int threads) : threads_(threads < 1 ? 1 : threads) {
  workers_.reserve(threads_ - 1);
  for (int t = 1; t < threads_; ++t) workers_.emplace_back([this, t] { worker(t); });
}

ThreadPool::~ThreadPool() {
  stop_.store(true, std::memory_order_release);
  job_generation_.fetch_add(1, std::memory_order_acq_rel);
  wakeAll();
  for (std::thread& w : workers_) w.join();
}

void ThreadPool::wakeAll() {
  // The lock orders this notify after a sleeper's check of the word it waits on.
  if (sleepers_.load(std::memory_order_seq_cst) == 0) return;
  std::lock_guard<std::mutex> lock(mutex_);
  wake_.notify_all();
}

void ThreadPool::waitChange(const std::atomic<std::uint64_t>& word, std::uint64_t seen) {
  const auto until = std::chrono::steady_clock::now() + kSpinTime;
  for (int i = 1;; ++i) {
    if (word.load(std::memory_order_acquire) != seen) return;
    cpuRelax();
    if ((i & 255) == 0 && std::chrono::steady_clock::now() > until) break;
  }
  std::unique_lock<std::mutex> lock(mutex_);
  sleepers_.fetch_add(1, std::memory_order_seq_cst);
  while (word.load(std::memory_order_seq_cst) == seen) wake_.wait(lock);
  sleepers_.fetch_sub(1, std::memory_order_seq_cst);
}

void ThreadPool::post(Job job, void* context) {
  if (threads_ == 1) return;
  if (!job_) {  // the first post; the workers read them only after the generation's change
    job_ = job;
    context_ = context;
  }
  job_generation_.fetch_add(1, std::memory_order_seq_cst);
  wakeAll();
}

void ThreadPool::worker(int thread) {
  std::uint64_t seen = 0;
  for (;;) {
    waitChange(job_generation_, seen);
    seen = job_generation_.load(std::memory_order_acquire);
    if (stop_.load(std::memory_order_acquire)) return;
    job_(context_, thread);
  }
}

}  // namespace fleetmpc
