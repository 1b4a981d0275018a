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
// A parked worker wakes itself this long before the next expected burst (markBurst): longer than
// a wake-up's latency here (tens of microseconds idle, more on a loaded machine).
constexpr auto kWakeLead = std::chrono::microseconds(300);
// Longer intervals predict nothing (the caller is not periodic).
constexpr auto kMaxPredicted = std::chrono::seconds(2);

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

bool ThreadPool::spinUntil(const std::atomic<std::uint64_t>& word, std::uint64_t seen,
                           Clock::time_point until) {
  for (int i = 1;; ++i) {
    if (word.load(std::memory_order_acquire) != seen) return true;
    cpuRelax();
    if ((i & 255) == 0 && Clock::now() > until) return false;
  }
}

bool ThreadPool::sleepUntil(const std::atomic<std::uint64_t>& word, std::uint64_t seen,
                            const Clock::time_point* until) {
  std::unique_lock<std::mutex> lock(mutex_);
  sleepers_.fetch_add(1, std::memory_order_seq_cst);
  bool changed = true;
  while (word.load(std::memory_order_seq_cst) == seen) {
    if (!until) {
      wake_.wait(lock);
    } else if (wake_.wait_until(lock, *until) == std::cv_status::timeout) {
      changed = word.load(std::memory_order_seq_cst) != seen;
      break;
    }
  }
  sleepers_.fetch_sub(1, std::memory_order_seq_cst);
  return changed;
}

void ThreadPool::waitChange(const std::atomic<std::uint64_t>& word, std::uint64_t seen) {
  if (spinUntil(word, seen, Clock::now() + kSpinTime)) return;
  // Parked until shortly before the next burst expected from the last interval (markBurst), then
  // spinning through it: the wake-up's latency falls before the burst instead of into its first
  // passes. A burst that does not come in time leaves the worker parked until the next post.
  const std::int64_t last = last_burst_.load(std::memory_order_relaxed);
  const std::int64_t interval = burst_interval_.load(std::memory_order_relaxed);
  if (last > 0 && interval > 0 && Clock::duration(interval) <= kMaxPredicted) {
    const Clock::time_point expected{Clock::duration(last + interval)};
    const Clock::time_point wake = expected - kWakeLead;
    if (Clock::now() < wake && sleepUntil(word, seen, &wake)) return;
    if (Clock::now() < expected + kSpinTime && spinUntil(word, seen, expected + kSpinTime)) return;
  }
  sleepUntil(word, seen, nullptr);
}

void ThreadPool::markBurst() {
  if (threads_ == 1) return;
  const std::int64_t now = Clock::now().time_since_epoch().count();
  const std::int64_t last = last_burst_.load(std::memory_order_relaxed);
  if (last > 0) burst_interval_.store(now - last, std::memory_order_relaxed);
  last_burst_.store(now, std::memory_order_relaxed);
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
