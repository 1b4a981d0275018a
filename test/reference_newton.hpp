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
/// The OCP with the input box (OptimalControlProblem::inputBox) as hard constraints, as the
/// converged mode poses it: the single-shooting cost V(U) of the Euler roll-out from x0 minimised
/// from U = z's head over the box by dense projected Newton (Bertsekas): inputs at a bound whose
/// gradient pushes outwards are held; the others take Newton's step on their block of the
/// Hessian (central differences of the adjoint gradient dtau H_u, LU), projected back into the
/// box and damped on the free gradient's norm; where that fails, the step of the Hessian with its
/// eigenvalues lifted to 1e-8, with an Armijo line search on V. Stops at ||H_u|| over the free
/// inputs <= tol; z gets U and the roll-out's X and Lambda. Returns that norm.
double referenceBoxMinimize(const OptimalControlProblem& p, const ReferenceLayout& l, double t,
                            const Vec& x0, Vec& z, double tol, int max_iterations = 100);

}  // namespace fleetmpc::testing
