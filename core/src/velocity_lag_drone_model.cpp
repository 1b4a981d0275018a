#include "fleetmpc/core/velocity_lag_drone_model.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace fleetmpc {

VelocityLagDroneModel::VelocityLagDroneModel(const VelocityDroneParams& params, double tau_z,
                                             double observer_gain)
    : p_(params), tau_z_(tau_z), inv_tau_z_(1.0 / tau_z), observer_gain_(observer_gain) {
  p_.validate();
  if (!(std::isfinite(tau_z) && tau_z > 0.0)) {
    throw std::invalid_argument("VelocityLagDroneModel: tau_z must be finite and > 0, got " +
                                std::to_string(tau_z));
  }
  if (!(observer_gain >= 0.0 && observer_gain <= 1.0)) {
    throw std::invalid_argument("VelocityLagDroneModel: observer_gain must be in [0, 1], got " +
                                std::to_string(observer_gain));
  }
}

DroneModelRegistry::Entry VelocityLagDroneModel::registryEntry() {
  std::vector<ModelParameter> ps = VelocityDroneModel::parameterList();
  ps.push_back(
      {"tau_z", 0.3, 0.0, 10.0, true, "s",
       "time constant of the vertical rate's lag: v_z' = (a_z z + b_z u_z - v_z) / tau_z"});
  ps.push_back({"observer_gain", 0.3, 0.0, 1.0, false, "",
                "share of the altitude innovation's v_z error corrected per update (1: deadbeat)"});
  return {"velocity_lag",
          "the velocity model with the vertical rate as a first-order lag (7 states)", ps,
          [](const ModelParameters& p) -> DroneModelPtr {
            return std::make_shared<VelocityLagDroneModel>(VelocityDroneModel::paramsFrom(p),
                                                           p.at("tau_z"), p.at("observer_gain"));
          }};
}

ModelParameters VelocityLagDroneModel::parameters() const {
  ModelParameters m = VelocityDroneModel(p_).parameters();
  m["tau_z"] = tau_z_;
  m["observer_gain"] = observer_gain_;
  return m;
}

Vec4 VelocityLagDroneModel::hoverInput(ConstVecRef x, double tau) const {
  return VelocityDroneModel::hoverInputFor(p_, x.data(), tau);
}

void VelocityLagDroneModel::estimate(const Vec6& measured, ConstVecRef previous,
                                     const Vec4& command, double dt, VecRef estimate) const {
  // The lag's exact solution over dt from (z0, v0) with the climb-rate command r held (a_z z
  // frozen at z0: exact for a_z = 0, the AR.Drone's):
  //   v(dt) = r + (v0 - r) e,  z(dt) = z0 + r dt + (v0 - r) tau (1 - e),  e = exp(-dt / tau).
  const double z0 = previous[kZ], v0 = previous[kVz];
  const double r = p_.a_z * z0 + p_.b_z * command[kUz];
  const double e = std::exp(-dt * inv_tau_z_);
  const double v_pred = r + (v0 - r) * e;
  const double z_pred = z0 + r * dt + (v0 - r) * tau_z_ * (1.0 - e);
  // An error d in v0 shows as d tau (1 - e) in z and d e in v(dt).
  const double sensitivity = tau_z_ * (1.0 - e);
  const double v0_error = sensitivity > 0.0 ? (measured[kZ] - z_pred) / sensitivity : 0.0;
  estimate.head<kMeasured>() = measured;
  estimate[kVz] = v_pred + observer_gain_ * v0_error * e;
}

void VelocityLagDroneModel::fKernel(const double* x, const double* u, double* dx,
                                    double* cache) const {
  const double c = std::cos(x[kPsi]), s = std::sin(x[kPsi]);
  if (cache) {
    cache[0] = c;
    cache[1] = s;
  }
  evaluate(x, u, c, s, dx);
}

void VelocityLagDroneModel::fKernelWithYawTrig(const double* x, const double* u, double* dx,
                                               double* cache) const {
  evaluate(x, u, cache[0], cache[1], dx);
}

inline void VelocityLagDroneModel::evaluate(const double* x, const double* u, double c, double s,
                                            double* dx) const {
  dx[kX] = x[kVx] * c - x[kVy] * s;
  dx[kY] = x[kVx] * s + x[kVy] * c;
  dx[kZ] = x[kVz];
  dx[kPsi] = p_.a_psi * x[kPsi] + p_.b_psi * u[kUpsi];
  dx[kVx] = p_.a_f * x[kVx] + p_.b_f * u[kUf];
  dx[kVy] = p_.a_s * x[kVy] + p_.b_s * u[kUs];
  dx[kVz] = (p_.a_z * x[kZ] + p_.b_z * u[kUz] - x[kVz]) * inv_tau_z_;
}

void VelocityLagDroneModel::vjpKernel(const double* x, const double* /*u*/, const double* l,
                                      double* hx, double* hu, const double* cache) const {
  const double c = cache ? cache[0] : std::cos(x[kPsi]);
  const double s = cache ? cache[1] : std::sin(x[kPsi]);
  const double vx = x[kVx], vy = x[kVy];
  hx[kX] = 0.0;
  hx[kY] = 0.0;
  hx[kZ] = l[kVz] * p_.a_z * inv_tau_z_;
  hx[kPsi] = l[kX] * (-vx * s - vy * c) + l[kY] * (vx * c - vy * s) + l[kPsi] * p_.a_psi;
  hx[kVx] = l[kX] * c + l[kY] * s + l[kVx] * p_.a_f;
  hx[kVy] = -l[kX] * s + l[kY] * c + l[kVy] * p_.a_s;
  hx[kVz] = l[kZ] - l[kVz] * inv_tau_z_;
  hu[kUf] = l[kVx] * p_.b_f;
  hu[kUs] = l[kVy] * p_.b_s;
  hu[kUz] = l[kVz] * p_.b_z * inv_tau_z_;
  hu[kUpsi] = l[kPsi] * p_.b_psi;
}

void VelocityLagDroneModel::jacobians(ConstVecRef x, ConstVecRef /*u*/, MatRef fx,
                                      MatRef fu) const {
  const double c = std::cos(x[kPsi]), s = std::sin(x[kPsi]);
  const double vx = x[kVx], vy = x[kVy];
  fx.setZero();
  fu.setZero();
  fx(kX, kPsi) = -vx * s - vy * c;
  fx(kX, kVx) = c;
  fx(kX, kVy) = -s;
  fx(kY, kPsi) = vx * c - vy * s;
  fx(kY, kVx) = s;
  fx(kY, kVy) = c;
  fx(kZ, kVz) = 1.0;
  fx(kPsi, kPsi) = p_.a_psi;
  fx(kVx, kVx) = p_.a_f;
  fx(kVy, kVy) = p_.a_s;
  fx(kVz, kZ) = p_.a_z * inv_tau_z_;
  fx(kVz, kVz) = -inv_tau_z_;
  fu(kPsi, kUpsi) = p_.b_psi;
  fu(kVx, kUf) = p_.b_f;
  fu(kVy, kUs) = p_.b_s;
  fu(kVz, kUz) = p_.b_z * inv_tau_z_;
}

}  // namespace fleetmpc
