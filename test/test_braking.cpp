// The failsafe layer of the fleet: the drone's own hover, braking paths, silent-drone envelopes and
// braking-safe plans, against the simulated plant (RK4 at 1 ms) as the independent reference.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <vector>

#include "fleetmpc/fleet/braking.hpp"
#include "fleetmpc/fleet/controller.hpp"
#include "fleetmpc/fleet/plant.hpp"
#include "fleetmpc/fleet/scenario.hpp"

namespace fleetmpc {
namespace {

const std::string kConfig = FLEETMPC_CONFIG_DIR;
constexpr double kPlantStep = 1e-3;

FailsafeSettings failsafe(double hold = 0.25) {
  FailsafeSettings f;
  f.command_hold = hold;
  f.min_separation = 0.5;
  return f;
}

Vec6 state(double x, double y, double psi, double vx, double vy) {
  return (Vec6() << x, y, 1.0, psi, vx, vy).finished();
}

// The plant flying u for `hold` seconds, then its own hover; positions every `step` seconds.
std::vector<Vec3> plantPath(const Vec6& x0, const Vec4& u, double hold, double step,
                            double duration, double tau = 0.5) {
  SimulatedDrone d(VelocityDroneParams{}, 0.0, 0.0, x0);
  std::vector<Vec3> out{d.position()};
  const long per_sample = std::lround(step / kPlantStep);
  const long n = std::lround(duration / kPlantStep);
  for (long k = 0; k < n; ++k) {
    if (k * kPlantStep < hold - 1e-12) {
      d.step(u, kPlantStep);
    } else {
      d.stepHover(tau, kPlantStep);
    }
    if ((k + 1) % per_sample == 0) out.push_back(d.position());
  }
  return out;
}

TEST(Hover, BodyVelocitiesDecayWithTheTimeConstantAndAltitudeAndYawAreHeld) {
  // Given a drone at 0.8 m/s forward and -0.5 m/s sideways (below the saturation of the hold)
  SimulatedDrone d(VelocityDroneParams{}, 0.0, 0.0, state(0, 0, 0.7, 0.8, -0.5));
  // When it hovers for one time constant
  for (int k = 0; k < 500; ++k) d.stepHover(0.5, kPlantStep);
  // Then its velocities are e^-1 of what they were (1 ms steps: 0.1 % of discretisation), and
  // altitude and yaw did not move.
  EXPECT_NEAR(d.state()[4], 0.8 * std::exp(-1.0), 1e-3);
  EXPECT_NEAR(d.state()[5], -0.5 * std::exp(-1.0), 1e-3);
  EXPECT_DOUBLE_EQ(d.state()[2], 1.0);
  EXPECT_DOUBLE_EQ(d.state()[3], 0.7);
  // And the hold never asks more than the drone's box.
  const Vec4 u = hoverInput(VelocityDroneParams{}, state(0, 0, 0, 5.0, -5.0), 0.5);
  EXPECT_DOUBLE_EQ(u[0], -1.0);
  EXPECT_DOUBLE_EQ(u[1], 1.0);
}

TEST(BrakingPredictor, PathIsThePlantsHoldingItsCommandThenHovering) {
  const BrakingPredictor b(failsafe());
  const VelocityDroneModel p;
  struct Case {
    Vec6 x;
    Vec4 u;
    double hold;
  };
  const Case cases[] = {{state(0, 0, 0.0, 1.0, 0.0), Vec4(1, 0, 0, 0), 0.25},
                        {state(1, -2, 2.0, 2.0, -1.0), Vec4(-0.3, 1, 0.2, 0.5), 0.55},
                        {state(0, 0, -1.0, 0.3, 0.3), Vec4(0, 0, 0, 0), 0.0}};
  for (const Case& c : cases) {
    const double step = b.sampleStep(c.hold);
    Vec3 path[BrakingPredictor::kMaxSamples];
    const int n = b.path(p, c.x, c.u, c.hold, step, path);
    ASSERT_GT(n, 10);
    const std::vector<Vec3> ref = plantPath(c.x, c.u, c.hold, step, step * (n - 1));
    ASSERT_EQ(static_cast<int>(ref.size()), n);
    double worst = 0.0;
    for (int k = 0; k < n; ++k) worst = std::max(worst, (path[k] - ref[k]).norm());
    // 5 ms Euler against 1 ms RK4: a prediction for a distance check with a 0.5 m gap.
    EXPECT_LT(worst, 0.02) << "hold " << c.hold;
    // It ends where the drone stops: the last 0.2 s move it less than 2 cm.
    const std::vector<Vec3> on = plantPath(c.x, c.u, c.hold, 0.2, step * (n - 1) + 0.2);
    EXPECT_LT((on.back() - on[on.size() - 2]).norm(), 0.02);
  }
}

TEST(SilentDroneEnvelope, ContainsThePathOfEveryMomentTheDroneMayStartToHover) {
  // Given a drone that went silent at 1.5 m/s with a turning command it may hold for 0.65 s
  const BrakingPredictor b(failsafe());
  const Vec6 x = state(0.5, 0.2, 0.3, 1.5, 0.4);
  const Vec4 u(0.8, -0.4, 0.1, 0.6);
  const double hold = 0.65;
  SilentDroneEnvelope e;
  e.compute(b, VelocityDroneModel{}, x, u, hold);
  // Then wherever between "hovers at once" and "holds the whole time" it switches, its true path
  // stays within 0.15 m of the envelope's points and within 0.45 m of a chain point (the chain's
  // balls of radius d = 1 m cover it with room to spare).
  double worst = 0.0, worst_chain = 0.0;
  for (double s = 0.0; s <= hold + 1e-9; s += 0.05) {
    for (const Vec3& q : plantPath(x, u, s, 0.02, 3.0)) {
      worst = std::max(worst, e.distance(q));
      double to_chain = std::numeric_limits<double>::infinity();
      for (const Vec3& c : e.chain) to_chain = std::min(to_chain, (c - q).norm());
      worst_chain = std::max(worst_chain, to_chain);
    }
  }
  std::printf("silent envelope: worst distance of a true path %.3f m, to the chain %.3f m\n", worst,
              worst_chain);
  EXPECT_LT(worst, 0.15);
  EXPECT_LT(worst_chain, 0.45);
  EXPECT_GT((e.chain[3] - e.chain[0]).norm(), 0.8) << "the chain spans the held path";
}

// Two drones, 2.2 m apart on the x axis, flying at each other at 1 m/s under full forward input.
struct HeadOn {
  std::vector<Vec6> states{state(-1.1, 0, 0.0, 1.0, 0), state(1.1, 0, M_PI, 1.0, 0)};
  std::vector<Vec4> commands{Vec4(1, 0, 0, 0), Vec4(1, 0, 0, 0)};
  VelocityDroneModel p;
  std::vector<const DroneModel*> models{&p, &p};
};

// Closest approach of the plants when the manager dies now: every drone holds `commands` for the
// hold time, drones in `hover` hover at once, then all hover.
double closestAfterDeath(const std::vector<Vec6>& x, const std::vector<Vec4>& u,
                         const std::vector<char>& hover, double hold) {
  std::vector<std::vector<Vec3>> paths;
  for (std::size_t i = 0; i < x.size(); ++i)
    paths.push_back(plantPath(x[i], u[i], hover[i] ? 0.0 : hold, 0.01, 3.0));
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < x.size(); ++i) {
    for (std::size_t j = i + 1; j < x.size(); ++j) {
      for (std::size_t k = 0; k < paths[i].size(); ++k)
        best = std::min(best, (paths[i][k] - paths[j][k]).norm());
    }
  }
  return best;
}

TEST(BrakingSafetyCheck, BrakesBothDronesOfAHeadOnApproachThatADeathWouldCollide) {
  HeadOn h;
  const std::vector<char> none(2, 0);
  ASSERT_LT(closestAfterDeath(h.states, h.commands, none, 0.25), 0.5) << "the case is unsafe";
  BrakingSafetyCheck check(failsafe());
  std::vector<Vec4> commands = h.commands;
  std::vector<char> brake;
  EXPECT_EQ(check.apply(h.models, h.states, &commands, &brake, nullptr, 0), 2);
  EXPECT_EQ(brake, std::vector<char>({1, 1}));
  for (int i = 0; i < 2; ++i) {
    EXPECT_EQ(commands[i], hoverInput(h.p, h.states[i], 0.5)) << "drone " << i;
  }
  // Braking now is safe, and the check's prediction of it agrees with the plants.
  const double plants = closestAfterDeath(h.states, commands, brake, 0.25);
  EXPECT_GE(plants, 0.5);
  EXPECT_GE(check.minClearance(), 0.5);
}

TEST(BrakingSafetyCheck, LeavesDronesAloneThatADeathWouldNotBringTogether) {
  HeadOn h;
  h.states[0][3] = M_PI;  // both fly away from each other
  h.states[1][3] = 0.0;
  BrakingSafetyCheck check(failsafe());
  std::vector<Vec4> commands = h.commands;
  std::vector<char> brake;
  EXPECT_EQ(check.apply(h.models, h.states, &commands, &brake, nullptr, 0), 0);
  EXPECT_EQ(commands, h.commands);
  EXPECT_EQ(brake, std::vector<char>({0, 0}));
  // Off: nothing is checked.
  FailsafeSettings off = failsafe();
  off.braking_check = false;
  BrakingSafetyCheck none(off);
  HeadOn g;
  commands = g.commands;
  EXPECT_EQ(none.apply(g.models, g.states, &commands, &brake, nullptr, 0), 0);
}

TEST(BrakingSafetyCheck, BrakesADroneWhoseBrakingPathEntersASilentDronesEnvelope) {
  // Given a silent drone that was hovering at the origin, and a drone 1.2 m away flying at it
  const BrakingPredictor b(failsafe());
  const VelocityDroneModel p;
  SilentDroneEnvelope silent;
  silent.compute(b, p, state(0, 0, 0, 0, 0), Vec4::Zero(), 0.0);
  const SilentDroneEnvelope* envelopes[] = {&silent};
  std::vector<Vec6> states{state(-1.2, 0, 0.0, 1.2, 0)};
  std::vector<Vec4> commands{Vec4(1, 0, 0, 0)};
  std::vector<const DroneModel*> models{&p};
  std::vector<char> brake;
  BrakingSafetyCheck check(failsafe());
  // When the check runs, the drone brakes; moved 3 m away it does not.
  EXPECT_EQ(check.apply(models, states, &commands, &brake, envelopes, 1), 1);
  EXPECT_EQ(brake[0], 1);
  states[0][0] = -4.2;
  commands[0] = Vec4(1, 0, 0, 0);
  EXPECT_EQ(check.apply(models, states, &commands, &brake, envelopes, 1), 0);
}

// Given a fleet flying its scenario in closed loop with braking-safe plans, when the manager dies
// after any one of its updates (every drone holds the last command for the watchdog time, then
// hovers), then no two drones come closer than the check's separation. Each update is tried.
double worstDeath(const Scenario& sc, bool check_on, int* brakes) {
  const int m = static_cast<int>(sc.drones.size());
  FleetController c(sc.drones, sc.obstacles, sc.pair_avoidance, sc.solver);
  FailsafeSettings f = sc.failsafe;
  f.braking_check = check_on;
  BrakingSafetyCheck check(f);
  std::vector<SimulatedDrone> plants;
  std::vector<const DroneModel*> models;
  for (int i = 0; i < m; ++i) {
    plants.emplace_back(sc.drones[i].model.velocity(), 0.0, 0.0, sc.drones[i].initial_state);
    models.push_back(&c.droneModel(i));
  }
  const double dt = sc.solver.sampling_period;
  const int updates = static_cast<int>(std::lround(sc.duration / dt));
  const int hold_steps = static_cast<int>(std::lround(f.command_hold / kPlantStep));
  std::vector<Vec6> x(m);
  std::vector<Vec4> u;
  std::vector<char> brake;
  double worst = std::numeric_limits<double>::infinity();
  *brakes = 0;
  for (int k = 0; k < updates; ++k) {
    for (int i = 0; i < m; ++i) {
      c.setTarget(i, sc.drones[i].targetAt(k * dt));
      x[i] = plants[i].state();
    }
    u = c.update(k * dt, x, {}).commands;
    *brakes += check.apply(models, x, &u, &brake, nullptr, 0);
    // The death: a copy of the plants flies on alone for 3 s.
    std::vector<SimulatedDrone> dead = plants;
    for (int s = 0; s < 3000; ++s) {
      for (int i = 0; i < m; ++i) {
        if (!brake[i] && s < hold_steps) {
          dead[i].step(u[i], kPlantStep);
        } else {
          dead[i].stepHover(f.hover_time_constant, kPlantStep);
        }
      }
      if (s % 10 != 9) continue;
      for (int i = 0; i < m; ++i) {
        for (int j = i + 1; j < m; ++j)
          worst = std::min(worst, (dead[i].position() - dead[j].position()).norm());
      }
    }
    for (int s = 0; s < std::lround(dt / kPlantStep); ++s) {
      for (int i = 0; i < m; ++i) {
        if (brake[i]) {
          plants[i].stepHover(f.hover_time_constant, kPlantStep);
        } else {
          plants[i].step(u[i], kPlantStep);
        }
      }
    }
  }
  return worst;
}

TEST(BrakingSafePlans, AManagerDeathAfterAnyUpdateKeepsTheDronesApart) {
  for (const char* name : {"fleet_swap4.yaml", "arena_circle8.yaml"}) {
    SCOPED_TRACE(name);
    Scenario sc = loadScenario(kConfig + "/" + name);
    sc.duration = std::min(sc.duration, 12.0);
    int brakes = 0;
    const double worst = worstDeath(sc, true, &brakes);
    std::printf("%s: closest approach after a manager death at any update %.3f m (%d brakes)\n",
                name, worst, brakes);
    EXPECT_GE(worst, sc.failsafe.min_separation);
  }
}

// Given drones that cruise fast towards each other (a far carrot, a weak sigmoid), when the check
// is off, then some manager death brings two of them within the separation; with it on, none.
TEST(BrakingSafePlans, WithoutTheCheckAFastCrossingIsUnsafeWithItItIsNot) {
  Scenario sc = loadScenario(kConfig + "/fleet_swap4.yaml");
  sc.duration = 8.0;
  sc.pair_avoidance.approach_distance = 6.0;
  sc.pair_avoidance.sigmoid.b = 1.0;
  int brakes_off = 0, brakes_on = 0;
  const double off = worstDeath(sc, false, &brakes_off);
  const double on = worstDeath(sc, true, &brakes_on);
  std::printf(
      "fast swap4: closest approach after a death %.3f m without the check, %.3f m with "
      "it (%d brakes)\n",
      off, on, brakes_on);
  EXPECT_LT(off, sc.failsafe.min_separation);
  EXPECT_GE(on, sc.failsafe.min_separation);
  EXPECT_GT(brakes_on, 0);
}

}  // namespace
}  // namespace fleetmpc
