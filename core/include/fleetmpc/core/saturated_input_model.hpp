#pragma once
#include "fleetmpc/core/dynamics.hpp"

namespace fleetmpc {

/// A smooth saturation s(w) mapping the optimiser's unconstrained input w into the box
/// [umin, umax] (Graichen and Petit's saturation-function transformation of input constraints):
/// identity on the inner part of the box, then a tanh knee that approaches the bound. C2, odd
/// about the box centre, s' in (0, 1].
struct SmoothSaturation {
  double center = 0.0, half_width = 1.0;
  double knee = 0.8;  ///< fraction of the half width that is passed through unchanged, in (0, 1)
  double value(double w) const;
  double slope(double w) const;
};

/// Wraps a model so that it sees s(w) instead of its input: x' = f(x, s(w)). The input bounds then
/// hold by construction for every w, and the optimality conditions stay smooth where an input
/// saturates, so the continuation never meets the singular multipliers of the dummy-input method.
/// The command to send is s(w) (applyToInputs), exactly what the prediction assumed.
class SaturatedInputModel final : public DynamicsModel {
 public:
  /// knee: see SmoothSaturation; umin < umax per input.
  SaturatedInputModel(DynamicsModelPtr inner, const Vec& umin, const Vec& umax, double knee = 0.8);
  std::string name() const override { return "SaturatedInput(" + inner_->name() + ")"; }
  int nx() const override { return inner_->nx(); }
  int nu() const override { return inner_->nu(); }
  int positionIndex() const override { return inner_->positionIndex(); }
  int yawIndex() const override { return inner_->yawIndex(); }
  int dataSize() const override { return inner_->dataSize(); }
  void fKernel(const double* x, const double* w, double* dx, double* cache) const override;
  bool yawTrigInCache() const override { return inner_->yawTrigInCache(); }
  void fKernelWithYawTrig(const double* x, const double* w, double* dx,
                          double* cache) const override;
  void vjpKernel(const double* x, const double* w, const double* lambda, double* hx, double* hw,
                 const double* cache) const override;
  void jacobians(ConstVecRef x, ConstVecRef w, MatRef fx, MatRef fw) const override;
  /// u = s(w), the physical command.
  void applyToInputs(ConstVecRef w, VecRef u) const;
  const SmoothSaturation& saturation(int i) const { return sat_[i]; }

 private:
  static constexpr int kMaxInputs = 16;
  void saturate(const double* w, double* u) const;  ///< u = s(w), nu() doubles each
  DynamicsModelPtr inner_;
  std::vector<SmoothSaturation> sat_;
};

}  // namespace fleetmpc
