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
/// A stationary point of the box-constrained single-shooting problem (the first phase of
/// referenceBoxMinimize below, without its saddle test): may be a saddle of V. With descent_only,
/// only the Armijo-tested steps on V (no Newton step on the gradient's norm).
double referenceBoxStationaryPoint(const OptimalControlProblem& p, const ReferenceLayout& l,
                                   double t, const Vec& x0, Vec& z, double tol,
                                   int max_iterations = 100, bool descent_only = false);
/// The OCP with the input box (OptimalControlProblem::inputBox) as hard constraints, as the
/// converged mode poses it: the single-shooting cost V(U) of the Euler roll-out from x0 minimised
/// from U = z's head over the box by dense projected Newton (Bertsekas): inputs at a bound whose
/// gradient pushes outwards are held; the others take Newton's step on their block of the
/// Hessian (central differences of the adjoint gradient dtau H_u, LU), projected back into the
/// box and damped on the free gradient's norm; where that fails, the step of the Hessian with its
/// eigenvalues lifted to 1e-8, with an Armijo line search on V. Stops at ||H_u|| over the free
/// inputs <= tol; z gets U and the roll-out's X and Lambda. A stationary point with negative
/// curvature (referenceFreeCurvature) is left along it both ways and V minimised downhill from
/// there, the lower minimum kept. Returns that norm.
double referenceBoxMinimize(const OptimalControlProblem& p, const ReferenceLayout& l, double t,
                            const Vec& x0, Vec& z, double tol, int max_iterations = 100);

/// The single-shooting cost V(U) of the Euler roll-out from x0 (U = z's head), the function
/// referenceBoxMinimize lowers: what tells two of its minima apart.
double referenceCost(const OptimalControlProblem& p, const ReferenceLayout& l, double t,
                     const Vec& x0, const Vec& z);

/// The least eigenvalue of V's Hessian (over dtau) on the inputs not held at a bound at z, with
/// its eigenvector in `direction` (zero on the held inputs): negative at a saddle.
double referenceFreeCurvature(const OptimalControlProblem& p, const ReferenceLayout& l, double t,
                              const Vec& x0, const Vec& z, Vec* direction = nullptr);

}  // namespace fleetmpc::testing
