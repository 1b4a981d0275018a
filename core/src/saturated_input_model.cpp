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

void SaturatedInputModel::saturate(const double* w, double* u) const {
  for (int i = 0; i < nu(); ++i) u[i] = sat_[i].value(w[i]);
}

void SaturatedInputModel::applyToInputs(ConstVecRef w, VecRef u) const {
  saturate(w.data(), u.data());
}

void SaturatedInputModel::fKernel(const double* x, const double* w, double* dx,
                                  double* cache) const {
  double u[kMaxInputs];  // fixed storage, no heap
  saturate(w, u);
  inner_->fKernel(x, u, dx, cache);
}

void SaturatedInputModel::fKernelWithYawTrig(const double* x, const double* w, double* dx,
                                             double* cache) const {
  double u[kMaxInputs];
  saturate(w, u);
  inner_->fKernelWithYawTrig(x, u, dx, cache);
}

void SaturatedInputModel::vjpKernel(const double* x, const double* w, const double* lambda,
                                    double* hx, double* hw, const double* cache) const {
  double u[kMaxInputs], hu[kMaxInputs];
  saturate(w, u);
  inner_->vjpKernel(x, u, lambda, hx, hu, cache);
  for (int i = 0; i < nu(); ++i) hw[i] = sat_[i].slope(w[i]) * hu[i];  // chain rule through s
}

void SaturatedInputModel::jacobians(ConstVecRef x, ConstVecRef w, MatRef fx, MatRef fw) const {
  Vec u(nu());
  applyToInputs(w, u);
  inner_->jacobians(x, u, fx, fw);
  for (int i = 0; i < nu(); ++i) fw.col(i) *= sat_[i].slope(w[i]);
}

}  // namespace fleetmpc
