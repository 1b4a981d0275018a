#pragma once
// Rate limit of repeated log lines (the manager's events, Cyclone DDS's own warnings): a flood of
// bad samples or garbage datagrams must not turn into megabytes of stderr.
#include <array>
#include <cstdint>
#include <cstdio>

namespace fleetmpc::service {

/// At most `burst` lines per kind (an event code and a drone; -1: no drone) in each window of
/// `window_s` seconds. Past that the lines are only counted, and when the window ends one summary
/// line "N more <code> events for drone D in the last S s" goes out (the next allow() or flush()
/// of that kind after the window, whichever comes first). A fixed table of kinds: no allocation
/// after construction; when it is full, the kinds beyond share one slot (code "other"). Not
/// thread-safe (one per thread, or behind a mutex).
class LogLimiter {
 public:
  /// Receives each summary line (without a newline). Default: stderr with `prefix`.
  using Sink = void (*)(void* ctx, const char* line);
  static constexpr int kCodeSize = 40;
  static constexpr int kSlots = 128;

  explicit LogLimiter(int burst = 5, double window_s = 1.0, const char* prefix = "[serve] ",
                      Sink sink = nullptr, void* ctx = nullptr);

  /// True when a line of this kind may be printed now (now_s: a steady clock in seconds).
  /// Prints the kind's summary first when its window has ended with lines suppressed.
  bool allow(const char* code, int64_t drone, double now_s);
  /// Prints the summaries of all windows that have ended (call it periodically) and forgets the
  /// quiet kinds.
  void flush(double now_s);
  /// Lines suppressed so far (all kinds), for tests and statistics.
  long suppressed() const { return suppressed_total_; }

 private:
  struct Slot {
    bool used = false;
    char code[kCodeSize] = {};
    int64_t drone = -1;
    double window_start = 0.0;
    int printed = 0;
    long suppressed = 0;
  };
  Slot* find(const char* code, int64_t drone, double now_s);
  void summarise(Slot& s, double now_s);
  int burst_;
  double window_s_;
  const char* prefix_;
  Sink sink_;
  void* ctx_;
  long suppressed_total_ = 0;
  std::array<Slot, kSlots> slots_;
  Slot other_;  ///< kinds beyond the table
};

}  // namespace fleetmpc::service
