#include "fleetmpc/core/dynamics.hpp"

#include <stdexcept>
#include <string>

namespace fleetmpc {
namespace {

void requireSize(const DynamicsModel& m, const char* what, Eigen::Index got, int want) {
  if (got != want) {
    throw std::invalid_argument(m.name() + ": " + what + " must have " + std::to_string(want) +
                                " entries, got " + std::to_string(got));
  }
}

}  // namespace

void DynamicsModel::f(ConstVecRef x, ConstVecRef u, VecRef dx) const {
  requireSize(*this, "x", x.size(), nx());
  requireSize(*this, "u", u.size(), nu());
  requireSize(*this, "dx", dx.size(), nx());
  fKernel(x.data(), u.data(), dx.data(), nullptr);
}

void DynamicsModel::vjp(ConstVecRef x, ConstVecRef u, ConstVecRef lambda, VecRef hx,
                        VecRef hu) const {
  requireSize(*this, "x", x.size(), nx());
  requireSize(*this, "u", u.size(), nu());
  requireSize(*this, "lambda", lambda.size(), nx());
  requireSize(*this, "hx", hx.size(), nx());
  requireSize(*this, "hu", hu.size(), nu());
  vjpKernel(x.data(), u.data(), lambda.data(), hx.data(), hu.data(), nullptr);
}

}  // namespace fleetmpc
