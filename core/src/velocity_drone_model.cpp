#include "fleetmpc/core/velocity_drone_model.hpp"

#include <cmath>
#include <stdexcept>

namespace fleetmpc {

void VelocityDroneParams::validate() const {
  const std::pair<const char*, double> fields[] = {{"a_z", a_z},     {"b_z", b_z}, {"a_psi", a_psi},
                                                   {"b_psi", b_psi}, {"a_f", a_f}, {"b_f", b_f},
                                                   {"a_s", a_s},     {"b_s", b_s}};
  for (const auto& [key, value] : fields) {
    if (!std::isfinite(value)) {
      throw std::invalid_argument(std::string("VelocityDroneParams.") + key +
                                  " must be finite, got " + std::to_string(value));
    }
  }
}

VelocityDroneModel::VelocityDroneModel(const VelocityDroneParams& params) : p_(params) {
  p_.validate();
}

void VelocityDroneModel::fKernel(const double* x, const double* u, double* dx,
                                 double* cache) const {
  const double c = std::cos(x[kPsi]), s = std::sin(x[kPsi]);
  if (cache) {
    cache[0] = c;
    cache[1] = s;
  }
  evaluate(x, u, c, s, dx);
}

void VelocityDroneModel::fKernelWithYawTrig(const double* x, const double* u, double* dx,
                                            double* cache) const {
  evaluate(x, u, cache[0], cache[1], dx);
}

inline void VelocityDroneModel::evaluate(const double* x, const double* u, double c, double s,
                                         double* dx) const {
  dx[kX] = x[kVx] * c - x[kVy] * s;
  dx[kY] = x[kVx] * s + x[kVy] * c;
  dx[kZ] = p_.a_z * x[kZ] + p_.b_z * u[kUz];
  dx[kPsi] = p_.a_psi * x[kPsi] + p_.b_psi * u[kUpsi];
  dx[kVx] = p_.a_f * x[kVx] + p_.b_f * u[kUf];
  dx[kVy] = p_.a_s * x[kVy] + p_.b_s * u[kUs];
}

void VelocityDroneModel::vjpKernel(const double* x, const double* /*u*/, const double* l,
                                   double* hx, double* hu, const double* cache) const {
  const double c = cache ? cache[0] : std::cos(x[kPsi]);
  const double s = cache ? cache[1] : std::sin(x[kPsi]);
  const double vx = x[kVx], vy = x[kVy];
  hx[kX] = 0.0;  // f does not depend on the position in the plane
  hx[kY] = 0.0;
  hx[kZ] = l[kZ] * p_.a_z;
  hx[kPsi] = l[kX] * (-vx * s - vy * c) + l[kY] * (vx * c - vy * s) + l[kPsi] * p_.a_psi;
  hx[kVx] = l[kX] * c + l[kY] * s + l[kVx] * p_.a_f;
  hx[kVy] = -l[kX] * s + l[kY] * c + l[kVy] * p_.a_s;
  hu[kUf] = l[kVx] * p_.b_f;
  hu[kUs] = l[kVy] * p_.b_s;
  hu[kUz] = l[kZ] * p_.b_z;
  hu[kUpsi] = l[kPsi] * p_.b_psi;
}

void VelocityDroneModel::jacobians(ConstVecRef x, ConstVecRef /*u*/, MatRef fx, MatRef fu) const {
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
  fx(kZ, kZ) = p_.a_z;
  fx(kPsi, kPsi) = p_.a_psi;
  fx(kVx, kVx) = p_.a_f;
  fx(kVy, kVy) = p_.a_s;
  fu(kZ, kUz) = p_.b_z;
  fu(kPsi, kUpsi) = p_.b_psi;
  fu(kVx, kUf) = p_.b_f;
  fu(kVy, kUs) = p_.b_s;
}

void ConstantVelocityPoint::fKernel(const double* x, const double* /*u*/, double* dx,
                                    double* /*cache*/) const {
  for (int k = 0; k < 3; ++k) {
    dx[k] = x[3 + k];
    dx[3 + k] = 0.0;
  }
}

void ConstantVelocityPoint::vjpKernel(const double* /*x*/, const double* /*u*/, const double* l,
                                      double* hx, double* /*hu*/, const double* /*cache*/) const {
  for (int k = 0; k < 3; ++k) {
    hx[k] = 0.0;
    hx[3 + k] = l[k];
  }
}

void ConstantVelocityPoint::jacobians(ConstVecRef /*x*/, ConstVecRef /*u*/, MatRef fx,
                                      MatRef fu) const {
  fx.setZero();
  fu.setZero();
  fx.topRightCorner<3, 3>().setIdentity();
}

}  // namespace fleetmpc
