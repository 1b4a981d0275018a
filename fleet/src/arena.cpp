#include "fleetmpc/fleet/arena.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace fleetmpc {

double circleRadius(int m, double keep_out) {
  if (m < 2) return 3.0;
  return std::max(3.0, kCircleSpacing * keep_out / (2.0 * std::sin(M_PI / m)));
}

Scenario circleScenario(int m, const Scenario& base) {
  if (m < 1)
    throw std::invalid_argument("circleScenario: at least one drone, got " + std::to_string(m));
  if (base.drones.empty()) throw std::invalid_argument("circleScenario: the base has no drone");
  Scenario sc = base;
  sc.name = "circle" + std::to_string(m);
  sc.source = base.source + " (circle of " + std::to_string(m) + ")";
  const DroneSpec& model = base.drones.front();
  const double altitude = model.initial_state[2];
  const double r = circleRadius(m, base.pair_avoidance.sigmoid.d);
  const double wall = r + kCircleArenaClearance;
  for (int a = 0; a < 2; ++a) {
    sc.arena.min[a] = -wall;
    sc.arena.max[a] = wall;
  }
  sc.drones.clear();
  for (int i = 0; i < m; ++i) {
    DroneSpec d = model;
    d.id = i;
    const double a = 2.0 * M_PI * i / m;
    d.initial_state << r * std::cos(a), r * std::sin(a), altitude, 0, 0, 0;
    TargetChange goal;
    goal.state << -d.initial_state[0], -d.initial_state[1], altitude, 0, 0, 0;
    d.targets = {goal};
    sc.drones.push_back(d);
  }
  sc.validate();
  return sc;
}

}  // namespace fleetmpc
