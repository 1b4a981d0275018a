#pragma once
// Checks on incoming samples, kept free of DDS so they are tested directly.
#include <cstddef>
#include <cstdint>

#include "FleetTypes.h"
#include "service_config.hpp"

namespace fleetmpc::service {

/// True when every field is finite and within the limits; otherwise false with the fault in `why`
/// (e.g. "z is NaN", "x = 1e+09 outside +-100 m"). No allocation.
bool validState(const fleetmpc_msg_DroneState& s, const StateLimits& limits, char* why,
                std::size_t why_size);
bool validTarget(const fleetmpc_msg_DroneTarget& s, const StateLimits& limits, char* why,
                 std::size_t why_size);

/// Sequence numbers of one sample stream (one drone's states or targets). A new writer (its
/// instance handle differs) restarts the stream, so a restarted simulator is accepted.
class SequenceFilter {
 public:
  enum class Verdict { kAccept, kOld };
  Verdict check(uint64_t seq, uint64_t writer);
  uint32_t discardedOld() const { return discarded_old_; }
  uint32_t gaps() const { return gaps_; }
  void reset() { has_last_ = false; }

 private:
  bool has_last_ = false;
  uint64_t last_seq_ = 0, last_writer_ = 0;
  uint32_t discarded_old_ = 0, gaps_ = 0;
};

}  // namespace fleetmpc::service
