#pragma once
#include "fleetmpc/core/drone_model.hpp"

namespace fleetmpc {

/// Parameters of the semilinear velocity-command quadrotor model (paper eq. 3). Defaults: the
/// Parrot AR.Drone 2.0 identification of the paper (section II-A). Another drone type is another
/// parameter set. Ranges (the scenario loader's): a_* [1/s] in [-50, 50], b_* (m/s^2, m/s or rad/s
/// per unit command) in (0, 50].
struct VelocityDroneParams {
  double a_z = 0.0, b_z = 1.0;
  double a_psi = 0.0, b_psi = 1.6;
  double a_f = -0.5092, b_f = 1.458;
  double a_s = -0.5092, b_s = 1.458;
  /// Throws std::invalid_argument naming the field if a parameter is not finite.
  void validate() const;
};

/// Velocity-command quadrotor, paper eq. (3), with the sign of eq. (3) for u_s (positive = left).
/// State  x = [x_W, y_W, z_W, psi, vx_V, vy_V] (the measured six), input u = [u_f, u_s, u_z,
/// u_psi]. Registry type "velocity", the fleet's default.
class VelocityDroneModel final : public DroneModel {
 public:
  static constexpr int kNx = 6;
  static constexpr int kNu = 4;

  explicit VelocityDroneModel(const VelocityDroneParams& params = {});
  const VelocityDroneParams& params() const { return p_; }
  /// The registry's entry: type "velocity", the eight parameters of VelocityDroneParams with the
  /// scenario loader's ranges.
  static DroneModelRegistry::Entry registryEntry();
  /// The a_*, b_* of a parameter set (the velocity model's names; defaults where absent).
  static VelocityDroneParams paramsFrom(const ModelParameters& p);
  /// The velocity parameters as a registry parameter list (the models that extend this one).
  static std::vector<ModelParameter> parameterList();
  /// hoverInput of these parameters at the measured six states (the simulator's own hover too).
  static Vec4 hoverInputFor(const VelocityDroneParams& p, const double* x, double time_constant);

  std::string name() const override { return "VelocityDroneModel"; }
  std::string type() const override { return "velocity"; }
  ModelParameters parameters() const override;
  Vec4 hoverInput(ConstVecRef x, double time_constant) const override;
  int nx() const override { return kNx; }
  int dataSize() const override { return 2; }  // cos(psi), sin(psi)
  void fKernel(const double* x, const double* u, double* dx, double* cache) const override;
  bool yawTrigInCache() const override { return true; }
  void fKernelWithYawTrig(const double* x, const double* u, double* dx,
                          double* cache) const override;
  void vjpKernel(const double* x, const double* u, const double* lambda, double* hx, double* hu,
                 const double* cache) const override;
  void jacobians(ConstVecRef x, ConstVecRef u, MatRef fx, MatRef fu) const override;
  /// DroneModel::eulerSteps with the kernel and the hover inlined, the yaw's cos and sin only
  /// when the yaw moved (a hover holds it).
  void eulerSteps(double* x, double* data, const Vec4& u, int held, double tau, int hover,
                  double h) const override;

 private:
  void evaluate(const double* x, const double* u, double c, double s, double* dx) const;
  VelocityDroneParams p_;
};

/// A point moving at constant velocity, carried as extra states so that the controller predicts a
/// moving obstacle over the horizon (paper section IV-A): x = [p (3), v (3)], p' = v, v' = 0, no
/// input.
class ConstantVelocityPoint final : public DynamicsModel {
 public:
  std::string name() const override { return "ConstantVelocityPoint"; }
  int nx() const override { return 6; }
  int nu() const override { return 0; }
  int positionIndex() const override { return 0; }
  void fKernel(const double* x, const double* u, double* dx, double* cache) const override;
  void vjpKernel(const double* x, const double* u, const double* lambda, double* hx, double* hu,
                 const double* cache) const override;
  void jacobians(ConstVecRef x, ConstVecRef u, MatRef fx, MatRef fu) const override;
};

}  // namespace fleetmpc
