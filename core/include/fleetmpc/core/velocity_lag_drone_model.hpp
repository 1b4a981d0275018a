#pragma once
#include "fleetmpc/core/velocity_drone_model.hpp"

namespace fleetmpc {

/// The velocity model of paper eq. (3) with the vertical channel as a first-order lag: the
/// commanded climb rate a_z z + b_z u_z is reached through v_z' = (a_z z + b_z u_z - v_z) / tau_z,
/// and z' = v_z (the input lag the paper mentions for the AR.Drone; the simulator's plant.lag_z
/// is the same lag). State x = [x_W, y_W, z_W, psi, vx_V, vy_V, v_z]: the measured six and the
/// vertical rate, which estimate() observes from the altitude and the command. Registry type
/// "velocity_lag": the velocity model's parameters, tau_z and observer_gain.
class VelocityLagDroneModel final : public DroneModel {
 public:
  static constexpr int kNx = 7;
  static constexpr int kVz = 6;  ///< the internal state: the vertical rate [m/s]

  /// tau_z > 0 [s]; observer_gain in [0, 1] (estimate()). Throws std::invalid_argument otherwise.
  explicit VelocityLagDroneModel(const VelocityDroneParams& params = {}, double tau_z = 0.3,
                                 double observer_gain = 0.3);
  static DroneModelRegistry::Entry registryEntry();

  const VelocityDroneParams& params() const { return p_; }
  double tauZ() const { return tau_z_; }

  std::string name() const override { return "VelocityLagDroneModel"; }
  std::string type() const override { return "velocity_lag"; }
  ModelParameters parameters() const override;
  /// The velocity model's hover (z' = 0 at rest): the lag settles the climb rate by itself.
  Vec4 hoverInput(ConstVecRef x, double time_constant) const override;
  /// Measured six, and v_z propagated exactly over dt with the command held (the lag's solution
  /// from the previous estimate), corrected by observer_gain times the v_z error that explains the
  /// altitude's innovation (the measured z minus the z that propagation predicts): 1 removes it
  /// at once (deadbeat), 0 is open loop; measurement noise argues for less than 1.
  void estimate(const Vec6& measured, ConstVecRef previous, const Vec4& command, double dt,
                VecRef estimate) const override;

  int nx() const override { return kNx; }
  int dataSize() const override { return 2; }  // cos(psi), sin(psi)
  void fKernel(const double* x, const double* u, double* dx, double* cache) const override;
  bool yawTrigInCache() const override { return true; }
  void fKernelWithYawTrig(const double* x, const double* u, double* dx,
                          double* cache) const override;
  void vjpKernel(const double* x, const double* u, const double* lambda, double* hx, double* hu,
                 const double* cache) const override;
  void jacobians(ConstVecRef x, ConstVecRef u, MatRef fx, MatRef fu) const override;

 private:
  void evaluate(const double* x, const double* u, double c, double s, double* dx) const;
  VelocityDroneParams p_;
  double tau_z_, inv_tau_z_, observer_gain_;
};

}  // namespace fleetmpc
