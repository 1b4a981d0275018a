#include "fleetmpc/fleet/plant.hpp"

#include <cmath>

namespace fleetmpc {

SimulatedDrone::SimulatedDrone(const VelocityDroneParams& params, double lag_z, double lag_psi,
                               const Vec6& initial_state)
    : p_(params), lag_z_(lag_z), lag_psi_(lag_psi) {
  setState(initial_state);
}

void SimulatedDrone::setState(const Vec6& s) {
  s_.head<6>() = s;
  s_[6] = 0.0;
  s_[7] = 0.0;
}

Vec6 SimulatedDrone::state() const {
  Vec6 x = s_.head<6>();
  x[3] = wrapAngle(x[3]);
  return x;
}

SimulatedDrone::State SimulatedDrone::derivative(const State& s, const Vec4& u) const {
  State d;
  const double c = std::cos(s[3]), sn = std::sin(s[3]);
  d[0] = s[4] * c - s[5] * sn;
  d[1] = s[4] * sn + s[5] * c;
  const double z_rate = p_.a_z * s[2] + p_.b_z * u[2];
  const double psi_rate = p_.a_psi * s[3] + p_.b_psi * u[3];
  // With a lag the commanded rate is reached through a first-order filter (unmodelled dynamics).
  if (lag_z_ > 0.0) {
    d[2] = s[6];
    d[6] = (z_rate - s[6]) / lag_z_;
  } else {
    d[2] = z_rate;
    d[6] = 0.0;
  }
  if (lag_psi_ > 0.0) {
    d[3] = s[7];
    d[7] = (psi_rate - s[7]) / lag_psi_;
  } else {
    d[3] = psi_rate;
    d[7] = 0.0;
  }
  d[4] = p_.a_f * s[4] + p_.b_f * u[0];
  d[5] = p_.a_s * s[5] + p_.b_s * u[1];
  return d;
}

void SimulatedDrone::step(const Vec4& command, double dt) {
  const Vec4 u = command.cwiseMax(-1.0).cwiseMin(1.0);
  const State k1 = derivative(s_, u);
  const State k2 = derivative(s_ + 0.5 * dt * k1, u);
  const State k3 = derivative(s_ + 0.5 * dt * k2, u);
  const State k4 = derivative(s_ + dt * k3, u);
  s_ += dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
}

void SimulatedDrone::stepHover(double time_constant, double dt) {
  step(hoverInput(p_, state(), time_constant), dt);
}

Vec6 StateNoise::apply(const Vec6& x) {
  if (std_.isZero(0.0)) return x;
  Vec6 y = x;
  for (int i = 0; i < 6; ++i) y[i] += std_[i] * normal_(rng_);
  y[3] = wrapAngle(y[3]);
  return y;
}

}  // namespace fleetmpc
