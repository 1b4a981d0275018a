#include "sample_validation.hpp"

#include <cmath>
#include <cstdio>

namespace fleetmpc::service {
namespace {

struct Field {
  const char* name;
  double value;
  double limit;  // |value| <= limit; infinity: only finiteness
};

template <std::size_t N>
bool checkFields(const Field (&fields)[N], char* why, std::size_t why_size) {
  for (const Field& f : fields) {
    if (std::isnan(f.value)) {
      std::snprintf(why, why_size, "%s is NaN", f.name);
      return false;
    }
    if (std::isinf(f.value)) {
      std::snprintf(why, why_size, "%s is infinite", f.name);
      return false;
    }
    if (std::abs(f.value) > f.limit) {
      std::snprintf(why, why_size, "%s = %g outside +-%g", f.name, f.value, f.limit);
      return false;
    }
  }
  return true;
}

constexpr double kAny = INFINITY;

}  // namespace

namespace {
// States and targets carry the same six fields with the same limits.
template <class Msg>
bool validFields(const Msg& s, const StateLimits& l, char* why, std::size_t why_size) {
  const Field fields[] = {{"x", s.x, l.max_abs_position}, {"y", s.y, l.max_abs_position},
                          {"z", s.z, l.max_abs_position}, {"psi", s.psi, kAny},
                          {"vx", s.vx, l.max_speed},      {"vy", s.vy, l.max_speed}};
  return checkFields(fields, why, why_size);
}
}  // namespace

bool validState(const fleetmpc_msg_DroneState& s, const StateLimits& l, char* why,
                std::size_t why_size) {
  return validFields(s, l, why, why_size);
}

bool validTarget(const fleetmpc_msg_DroneTarget& s, const StateLimits& l, char* why,
                 std::size_t why_size) {
  return validFields(s, l, why, why_size);
}

SequenceFilter::Verdict SequenceFilter::check(uint64_t seq, uint64_t writer) {
  if (has_last_ && writer == last_writer_) {
    if (seq <= last_seq_) {
      ++discarded_old_;
      return Verdict::kOld;
    }
    gaps_ += static_cast<uint32_t>(seq - last_seq_ - 1);
  }
  has_last_ = true;
  last_seq_ = seq;
  last_writer_ = writer;
  return Verdict::kAccept;
}

}  // namespace fleetmpc::service
