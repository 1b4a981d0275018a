#pragma once
// An independent reference solve of the discretised OCP: all of (U, X, Lambda) as unknowns, the
// full residual F of docs/design.md written out directly from the problem's functions, a dense
// Jacobian by central differences and Newton with Eigen's LU. Slow and simple on purpose.
#include "fleetmpc/core/ocp.hpp"

namespace fleetmpc::testing {

struct ReferenceLayout {
  int nx, nu, n;
  double dtau;
  int size() const { return n * nu + 2 * n * nx; }
  // z = [U (n*nu), X_1..X_n (n*nx), Lambda_1..Lambda_n (n*nx)]
};

/// F(z) at (t, x0): [Fx_1..Fx_n, Flambda_1..Flambda_n, Fu_0..Fu_{n-1}].
Vec referenceResidual(const OptimalControlProblem& p, const ReferenceLayout& l, double t,
                      const Vec& x0, const Vec& z);
/// Dense dF/dz by central differences.
Mat referenceJacobian(const OptimalControlProblem& p, const ReferenceLayout& l, double t,
                      const Vec& x0, const Vec& z);
/// Newton from z until ||F|| <= tol; returns the final ||F||.
double referenceNewton(const OptimalControlProblem& p, const ReferenceLayout& l, double t,
                       const Vec& x0, Vec& z, double tol, int max_iterations = 50);
/// referenceNewton with a backtracking line search on ||F|| (for the closed-loop reference, whose
/// warm start is far after a target step). Returns the final ||F||.
double referenceNewtonDamped(const OptimalControlProblem& p, const ReferenceLayout& l, double t,
                             const Vec& x0, Vec& z, double tol, int max_iterations = 50);

}  // namespace fleetmpc::testing
