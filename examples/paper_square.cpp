// The paper's single-drone OCP built from core types (velocity model, quadratic tracking, input
// bounds by the dummy-input method, CMSCGMRES), flown in closed loop on the simulated drone from
// (-1, 1, 1) to the origin at 1 m altitude. Prints the final position error.
#include <cstdio>
#include <memory>

#include "fleetmpc/core/cmscgmres.hpp"
#include "fleetmpc/core/cost_terms.hpp"
#include "fleetmpc/core/velocity_drone_model.hpp"
#include "fleetmpc/fleet/plant.hpp"

int main() {
  using namespace fleetmpc;
  OptimalControlProblem ocp;
  const VelocityDroneParams model;  // the paper's identified parameters
  ocp.addBlock(std::make_shared<VelocityDroneModel>(model));
  const Vec6 q = (Vec6() << 1, 1, 1, 1, 0, 0).finished();  // paper eq. (8); terminal weight = Q
  auto tracking =
      std::make_shared<QuadraticTrackingCost>(0, 0, q, Vec4::Ones(), q, VelocityDroneModel::kPsi);
  const Vec6 target = (Vec6() << 0, 0, 1, 0, 0, 0).finished();
  tracking->setTarget(target);
  ocp.addCost(tracking);
  ocp.addCost(std::make_shared<InputBoundCost>(0, -Vec4::Ones(), Vec4::Ones()));  // |u_i| <= 1

  SolverSettings settings;  // the paper's: T = 1 s, N = 10, kmax = 10, zeta = 10, dt = 0.1 s
  settings.max_correctors = 2;
  CmscgmresSolver solver(&ocp, settings);

  const Vec6 start = (Vec6() << -1, 1, 1, 0, 0, 0).finished();
  SimulatedDrone drone(model, 0.0, 0.0, start);
  const double dt = settings.sampling_period;
  solver.initialize(0.0, drone.state());
  for (int k = 0; k < 100; ++k) {  // 10 s
    const Vec6 x = drone.state();
    if (k > 0 && solver.update(k * dt, x).status != SolveStatus::kOk) return 1;
    const Vec4 u = solver.firstInput();
    for (int i = 0; i < 100; ++i) drone.step(u, dt / 100);  // 1 ms plant steps
  }
  const double err = (drone.position() - target.head<3>()).norm();
  std::printf("paper_square: final position error %.4f m after 10 s\n", err);
  return err < 0.05 ? 0 : 1;
}
