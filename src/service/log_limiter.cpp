#include "log_limiter.hpp"

#include <cstring>

namespace fleetmpc::service {

LogLimiter::LogLimiter(int burst, double window_s, const char* prefix, Sink sink, void* ctx)
    : burst_(burst), window_s_(window_s), prefix_(prefix), sink_(sink), ctx_(ctx) {
  other_.used = true;
  std::snprintf(other_.code, sizeof other_.code, "other");
}

LogLimiter::Slot* LogLimiter::find(const char* code, int64_t drone, double now_s) {
  Slot* free_slot = nullptr;
  for (Slot& s : slots_) {
    if (!s.used) {
      if (!free_slot) free_slot = &s;
      continue;
    }
    if (s.drone == drone && std::strncmp(s.code, code, kCodeSize - 1) == 0) return &s;
  }
  if (!free_slot) return &other_;
  free_slot->used = true;
  std::snprintf(free_slot->code, sizeof free_slot->code, "%s", code);
  free_slot->drone = drone;
  free_slot->window_start = now_s;
  free_slot->printed = 0;
  free_slot->suppressed = 0;
  return free_slot;
}

void LogLimiter::summarise(Slot& s, double now_s) {
  if (s.suppressed > 0) {
    char line[160];
    const double span = now_s - s.window_start;
    if (s.drone >= 0) {
      std::snprintf(line, sizeof line, "%ld more %s events for drone %lld in the last %.1f s",
                    s.suppressed, s.code, static_cast<long long>(s.drone), span);
    } else {
      std::snprintf(line, sizeof line, "%ld more %s events in the last %.1f s", s.suppressed,
                    s.code, span);
    }
    if (sink_) {
      sink_(ctx_, line);
    } else {
      std::fprintf(stderr, "%s%s\n", prefix_, line);
    }
  }
  s.window_start = now_s;
  s.printed = 0;
  s.suppressed = 0;
}

bool LogLimiter::allow(const char* code, int64_t drone, double now_s) {
  Slot& s = *find(code, drone, now_s);
  if (now_s - s.window_start >= window_s_) summarise(s, now_s);
  if (s.printed < burst_) {
    ++s.printed;
    return true;
  }
  ++s.suppressed;
  ++suppressed_total_;
  return false;
}

void LogLimiter::flush(double now_s) {
  for (Slot* s = slots_.data(); s != slots_.data() + slots_.size(); ++s) {
    if (!s->used || now_s - s->window_start < window_s_) continue;
    const bool quiet = s->suppressed == 0;
    summarise(*s, now_s);
    if (quiet) s->used = false;  // a kind that stopped: its slot is free again
  }
  if (now_s - other_.window_start >= window_s_) summarise(other_, now_s);
}

}  // namespace fleetmpc::service
