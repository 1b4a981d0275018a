#include "fleetmpc/core/velocity_drone_model.hpp"

#include "fleetmpc/core/batch_math.hpp"

#include <algorithm>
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

std::vector<ModelParameter> VelocityDroneModel::parameterList() {
  // a_*: the velocity's decay rate, |a| <= 50 1/s (a 20 ms time constant; the AR.Drone's is 2 s);
  // b_*: the input's gain, (0, 50] (1.458 m/s^2 per unit command for the AR.Drone).
  const VelocityDroneParams d;
  const char* rate = "1/s";
  const char* gain = "per unit command";
  return {{"a_z", d.a_z, -50.0, 50.0, false, rate, "vertical: z' = a_z z + b_z u_z"},
          {"b_z", d.b_z, 0.0, 50.0, true, gain, "vertical rate per unit u_z [m/s]"},
          {"a_psi", d.a_psi, -50.0, 50.0, false, rate, "yaw: psi' = a_psi psi + b_psi u_psi"},
          {"b_psi", d.b_psi, 0.0, 50.0, true, gain, "yaw rate per unit u_psi [rad/s]"},
          {"a_f", d.a_f, -50.0, 50.0, false, rate, "forward velocity: v_x' = a_f v_x + b_f u_f"},
          {"b_f", d.b_f, 0.0, 50.0, true, gain, "forward gain [m/s^2]"},
          {"a_s", d.a_s, -50.0, 50.0, false, rate, "side velocity: v_y' = a_s v_y + b_s u_s"},
          {"b_s", d.b_s, 0.0, 50.0, true, gain, "side gain [m/s^2]"}};
}

VelocityDroneParams VelocityDroneModel::paramsFrom(const ModelParameters& p) {
  VelocityDroneParams v;
  const std::pair<const char*, double*> fields[] = {
      {"a_z", &v.a_z}, {"b_z", &v.b_z}, {"a_psi", &v.a_psi}, {"b_psi", &v.b_psi},
      {"a_f", &v.a_f}, {"b_f", &v.b_f}, {"a_s", &v.a_s},     {"b_s", &v.b_s}};
  for (const auto& [key, dst] : fields) {
    const auto it = p.find(key);
    if (it != p.end()) *dst = it->second;
  }
  return v;
}

DroneModelRegistry::Entry VelocityDroneModel::registryEntry() {
  return {"velocity", "the velocity-command model of paper eq. (3) (AR.Drone 2.0 defaults)",
          parameterList(), [](const ModelParameters& p) -> DroneModelPtr {
            return std::make_shared<VelocityDroneModel>(paramsFrom(p));
          }};
}

ModelParameters VelocityDroneModel::parameters() const {
  return {{"a_z", p_.a_z}, {"b_z", p_.b_z}, {"a_psi", p_.a_psi}, {"b_psi", p_.b_psi},
          {"a_f", p_.a_f}, {"b_f", p_.b_f}, {"a_s", p_.a_s},     {"b_s", p_.b_s}};
}

namespace {
// Input that makes rate a x + b u equal `want`, clamped to [-1, 1]; 0 where the input does not
// act.
double inputFor(double a, double b, double x, double want) {
  return b != 0.0 ? std::min(1.0, std::max(-1.0, (want - a * x) / b)) : 0.0;
}
}  // namespace

Vec4 VelocityDroneModel::hoverInputFor(const VelocityDroneParams& p, const double* x, double tau) {
  // v' = a v + b u = -v / tau for the body velocities; z' = 0, psi' = 0 where a_z, a_psi allow.
  const double k = -1.0 / tau;
  return Vec4(inputFor(p.a_f, p.b_f, x[kVx], k * x[kVx]),
              inputFor(p.a_s, p.b_s, x[kVy], k * x[kVy]), inputFor(p.a_z, p.b_z, x[kZ], 0.0),
              inputFor(p.a_psi, p.b_psi, x[kPsi], 0.0));
}

Vec4 VelocityDroneModel::hoverInput(ConstVecRef x, double tau) const {
  return hoverInputFor(p_, x.data(), tau);
}

void VelocityDroneModel::fKernel(const double* x, const double* u, double* dx,
                                 double* cache) const {
  double c, s;
  sinCos(x[kPsi], &s, &c);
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

void VelocityDroneModel::eulerSteps(double* x, double* data, const Vec4& u, int held, double tau,
                                    int hover, double h) const {
  // hoverInputFor's inputs as gains per channel, once per call: (want - a v) / b with want =
  // -v / tau for the body velocities and 0 for altitude and yaw is clamp(g v).
  const auto gain = [](double a, double b, double k) { return b != 0.0 ? (k - a) / b : 0.0; };
  const double k = -1.0 / tau;
  const double gf = gain(p_.a_f, p_.b_f, k), gs = gain(p_.a_s, p_.b_s, k);
  const double gz = gain(p_.a_z, p_.b_z, 0.0), gpsi = gain(p_.a_psi, p_.b_psi, 0.0);
  const auto unit = [](double v) { return std::min(1.0, std::max(-1.0, v)); };
  // Locals: stores through x could alias the parameters, which would be reloaded every step.
  const VelocityDroneParams p = p_;
  double px = x[kX], py = x[kY], pz = x[kZ], psi = x[kPsi], vx = x[kVx], vy = x[kVy];
  double uf = u[kUf], us = u[kUs], uz = u[kUz], upsi = u[kUpsi];
  // The data is cos and sin of the yaw (fKernel's): the path's trigonometry once, not per call.
  double c, s;
  if (data) {
    c = data[0];
    s = data[1];
  } else {
    sinCos(psi, &s, &c);
  }
  for (int step = 0; step < held + hover; ++step) {
    if (step >= held) {
      uf = unit(gf * vx);
      us = unit(gs * vy);
      uz = unit(gz * pz);
      upsi = unit(gpsi * psi);
    }
    // x += h f(x, u), every rate from the step's start (eq. 3)
    const double dpx = vx * c - vy * s, dpy = vx * s + vy * c;
    const double dpsi = p.a_psi * psi + p.b_psi * upsi;
    px += h * dpx;
    py += h * dpy;
    pz += h * (p.a_z * pz + p.b_z * uz);
    vx += h * (p.a_f * vx + p.b_f * uf);
    vy += h * (p.a_s * vy + p.b_s * us);
    if (dpsi != 0.0) {  // a hover holds the yaw: its trigonometry stays
      psi += h * dpsi;
      sinCos(psi, &s, &c);
    }
  }
  x[kX] = px;
  x[kY] = py;
  x[kZ] = pz;
  x[kPsi] = psi;
  x[kVx] = vx;
  x[kVy] = vy;
  if (data) {
    data[0] = c;
    data[1] = s;
  }
}

void VelocityDroneModel::vjpKernel(const double* x, const double* /*u*/, const double* l,
                                   double* hx, double* hu, const double* cache) const {
  double c, s;
  if (cache) {
    c = cache[0];
    s = cache[1];
  } else {
    sinCos(x[kPsi], &s, &c);
  }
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
  double c, s;
  sinCos(x[kPsi], &s, &c);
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
