#pragma once
// Heap allocation counting for the no-allocation tests. Eigen allocates with malloc, and
// operator new goes through malloc too, so malloc itself is interposed (glibc lets the executable
// do so; __libc_malloc is the real one). Include in exactly one source file of a test executable.
//
// By default every thread counts; a test that wants one thread only (the DDS manager loop, with
// Cyclone's threads running beside it) sets g_count_all_threads = false and t_count_this_thread
// on that thread. AddressSanitizer owns malloc: under it nothing is counted
// (kAllocationsCounted is false and tests skip).
#include <atomic>
#include <cstdlib>

namespace fleetmpc::test_support {

#if defined(__SANITIZE_ADDRESS__)
inline constexpr bool kAllocationsCounted = false;
#else
inline constexpr bool kAllocationsCounted = true;
#endif
inline std::atomic<long> g_allocations{0};
inline std::atomic<bool> g_count_all_threads{true};
inline thread_local bool t_count_this_thread = false;

inline void countAllocation() {
  if (g_count_all_threads.load(std::memory_order_relaxed) || t_count_this_thread) ++g_allocations;
}

}  // namespace fleetmpc::test_support

#if !defined(__SANITIZE_ADDRESS__)
extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* malloc(std::size_t n) {
  fleetmpc::test_support::countAllocation();
  return __libc_malloc(n);
}
void* calloc(std::size_t n, std::size_t m) {
  fleetmpc::test_support::countAllocation();
  return __libc_calloc(n, m);
}
void* realloc(void* p, std::size_t n) {
  fleetmpc::test_support::countAllocation();
  return __libc_realloc(p, n);
}
}
#endif
