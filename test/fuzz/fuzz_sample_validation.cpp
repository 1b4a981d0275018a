// libFuzzer target: the DDS sample validator. The bytes are a DroneState and a DroneTarget as
// they arrive (copied into the structs: any bit pattern, NaN, Inf, denormals); the first 16 bytes
// also give the limits. An accepted sample must be finite and within the limits.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>

#include "sample_validation.hpp"

namespace {
template <class Msg>
void check(const Msg& m, const fleetmpc::service::StateLimits& l, bool accepted) {
  if (!accepted) return;
  const double pos[] = {m.x, m.y, m.z}, vel[] = {m.vx, m.vy};
  for (double v : pos) {
    if (!std::isfinite(v) || std::abs(v) > l.max_abs_position) __builtin_trap();
  }
  for (double v : vel) {
    if (!std::isfinite(v) || std::abs(v) > l.max_speed) __builtin_trap();
  }
  if (!std::isfinite(m.psi)) __builtin_trap();
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  fleetmpc::service::StateLimits limits;
  if (size >= 16) {
    double a, b;
    std::memcpy(&a, data, 8);
    std::memcpy(&b, data + 8, 8);
    // The loader guarantees (0, 1e4] and (0, 100]; the validator must hold for any of those.
    if (std::isfinite(a) && a > 0.0 && a <= 1e4) limits.max_abs_position = a;
    if (std::isfinite(b) && b > 0.0 && b <= 100.0) limits.max_speed = b;
    data += 16;
    size -= 16;
  }
  char why[96];
  fleetmpc_msg_DroneState state{};
  if (size > 0) std::memcpy(&state, data, std::min(size, sizeof state));
  check(state, limits, fleetmpc::service::validState(state, limits, why, sizeof why));
  fleetmpc_msg_DroneTarget target{};
  if (size > 0) std::memcpy(&target, data, std::min(size, sizeof target));
  check(target, limits, fleetmpc::service::validTarget(target, limits, why, sizeof why));
  // A tiny buffer for the reason: truncated, never overrun.
  char tiny[4];
  fleetmpc::service::validState(state, limits, tiny, sizeof tiny);
  return 0;
}
