#pragma once
#include <random>

#include "fleetmpc/core/velocity_drone_model.hpp"
#include "fleetmpc/fleet/scenario.hpp"

namespace fleetmpc {

/// One simulated velocity-command drone: the model of eq. (3) with the plant's true parameters and
/// optional first-order lags on the vertical and yaw rates, integrated with RK4.
/// Internal state: [x, y, z, psi, vx, vy, w_z, w_psi] (the last two only act when a lag is set).
class SimulatedDrone {
 public:
  SimulatedDrone(const VelocityDroneParams& params, double lag_z, double lag_psi,
                 const Vec6& initial_state);
  /// Integrates one step dt holding the command u (clamped to [-1, 1] as the drone does).
  void step(const Vec4& u, double dt);
  /// One step dt of the drone's own hover (hoverInput with this time constant, from the state at
  /// the step's start): what it does when told to hover or when its watchdog expires.
  void stepHover(double time_constant, double dt);
  /// True state [x, y, z, psi, vx, vy], psi wrapped to (-pi, pi].
  Vec6 state() const;
  Vec3 position() const { return s_.head<3>(); }
  void setState(const Vec6& s);

 private:
  using State = Eigen::Matrix<double, 8, 1>;
  State derivative(const State& s, const Vec4& u) const;
  VelocityDroneParams p_;
  double lag_z_, lag_psi_;
  State s_;
};

/// Measurement noise source (Gaussian per state), deterministic from a seed.
class StateNoise {
 public:
  StateNoise(const Vec6& std_dev, unsigned seed) : std_(std_dev), rng_(seed) {}
  Vec6 apply(const Vec6& x);

 private:
  Vec6 std_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
};

}  // namespace fleetmpc
