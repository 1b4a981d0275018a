#include "fleetmpc/core/saturated_input_model.hpp"

#include <cmath>
#include <stdexcept>

namespace fleetmpc {

double SmoothSaturation::value(double w) const {
  const double e = w - center, a = knee * half_width, tail = half_width - a;
  const double ae = std::abs(e);
  if (ae <= a) return w;
  return center + std::copysign(a + tail * std::tanh((ae - a) / tail), e);
}

double SmoothSaturation::slope(double w) const {
  const double e = w - center, a = knee * half_width, tail = half_width - a;
  const double ae = std::abs(e);
  if (ae <= a) return 1.0;
  const double c = std::cosh((ae - a) / tail);
  return 1.0 / (c * c);
}

SaturatedInputModel::SaturatedInputModel(DynamicsModelPtr inner, const Vec& umin, const Vec& umax,
                                         double knee)
    : inner_(std::move(inner)) {
  if (!inner_) throw std::invalid_argument("SaturatedInputModel: null model");
  if (umin.size() != inner_->nu() || umax.size() != inner_->nu() || inner_->nu() > kMaxInputs) {
    throw std::invalid_argument("SaturatedInputModel: bounds must have " +
                                std::to_string(inner_->nu()) + " entries");
  }
  if (!(knee > 0.0 && knee < 1.0)) {
    throw std::invalid_argument("SaturatedInputModel.knee must be in (0, 1), got " +
                                std::to_string(knee));
  }
  for (int i = 0; i < inner_->nu(); ++i) {
    if (!(std::isfinite(umin[i]) && std::isfinite(umax[i]) && umin[i] < umax[i])) {
      throw std::invalid_argument("SaturatedInputModel: input " + std::to_string(i) +
                                  " needs finite umin < umax");
    }
    sat_.push_back({0.5 * (umin[i] + umax[i]), 0.5 * (umax[i] - umin[i]), knee});
  }
}

void SaturatedInputModel::applyToInputs(ConstVecRef w, VecRef u) const {
  for (int i = 0; i < nu(); ++i) u[i] = sat_[i].value(w[i]);
}

void SaturatedInputModel::evalF(ConstVecRef x, ConstVecRef w, VecRef dx, double* cache) const {
  Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxInputs, 1> u(nu());  // fixed storage, no heap
  applyToInputs(w, u);
  if (cache) {
    inner_->fCached(x, u, dx, cache);
  } else {
    inner_->f(x, u, dx);
  }
}

void SaturatedInputModel::evalVjp(ConstVecRef x, ConstVecRef w, ConstVecRef lambda, VecRef hx,
                                  VecRef hw, const double* cache) const {
  Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxInputs, 1> u(nu()), hu(nu());
  applyToInputs(w, u);
  hu.setZero();
  if (cache) {
    inner_->addVjpCached(x, u, lambda, hx, hu, cache);
  } else {
    inner_->addVjp(x, u, lambda, hx, hu);
  }
  for (int i = 0; i < nu(); ++i) hw[i] += sat_[i].slope(w[i]) * hu[i];  // chain rule through s
}

void SaturatedInputModel::f(ConstVecRef x, ConstVecRef w, VecRef dx) const {
  evalF(x, w, dx, nullptr);
}

void SaturatedInputModel::fCached(ConstVecRef x, ConstVecRef w, VecRef dx, double* cache) const {
  evalF(x, w, dx, cache);
}

void SaturatedInputModel::addVjp(ConstVecRef x, ConstVecRef w, ConstVecRef lambda, VecRef hx,
                                 VecRef hw) const {
  evalVjp(x, w, lambda, hx, hw, nullptr);
}

void SaturatedInputModel::addVjpCached(ConstVecRef x, ConstVecRef w, ConstVecRef lambda, VecRef hx,
                                       VecRef hw, const double* cache) const {
  evalVjp(x, w, lambda, hx, hw, cache);
}

void SaturatedInputModel::jacobians(ConstVecRef x, ConstVecRef w, MatRef fx, MatRef fw) const {
  Vec u(nu());
  applyToInputs(w, u);
  inner_->jacobians(x, u, fx, fw);
  for (int i = 0; i < nu(); ++i) fw.col(i) *= sat_[i].slope(w[i]);
}

}  // namespace fleetmpc
