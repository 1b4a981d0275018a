#include "reference_newton.hpp"

#include <Eigen/LU>

namespace fleetmpc::testing {

Vec referenceResidual(const OptimalControlProblem& p, const ReferenceLayout& l, double t,
                      const Vec& x0, const Vec& z) {
  const int nx = l.nx, nu = l.nu, n = l.n;
  auto U = [&](int i) { return z.segment(i * nu, nu); };
  auto X = [&](int i) -> Vec { return i == 0 ? x0 : Vec(z.segment(n * nu + (i - 1) * nx, nx)); };
  auto L = [&](int i) { return z.segment(n * nu + n * nx + (i - 1) * nx, nx); };
  Vec F(l.size());
  Vec dx(nx), hx(nx), hu(nu);
  for (int i = 1; i <= n; ++i) {
    p.dynamics(X(i - 1), U(i - 1), dx);
    F.segment((i - 1) * nx, nx) = X(i - 1) + l.dtau * dx - X(i);
  }
  for (int i = 1; i <= n; ++i) {
    if (i == n) {
      p.terminalGradient(t + n * l.dtau, X(n), hx);
      F.segment(n * nx + (n - 1) * nx, nx) = hx - L(n);
    } else {
      p.hamiltonianGradient(t + i * l.dtau, X(i), U(i), L(i + 1), hx, hu);
      F.segment(n * nx + (i - 1) * nx, nx) = L(i + 1) + l.dtau * hx - L(i);
    }
  }
  for (int i = 0; i < n; ++i) {
    Vec lam = L(i + 1);
    p.hamiltonianGradient(t + i * l.dtau, X(i), U(i), lam, hx, hu);
    F.segment(2 * n * nx + i * nu, nu) = hu;
  }
  return F;
}

Mat referenceJacobian(const OptimalControlProblem& p, const ReferenceLayout& l, double t,
                      const Vec& x0, const Vec& z) {
  const double eps = 1e-6;
  Mat J(l.size(), l.size());
  for (int j = 0; j < l.size(); ++j) {
    Vec zp = z, zm = z;
    zp[j] += eps;
    zm[j] -= eps;
    J.col(j) =
        (referenceResidual(p, l, t, x0, zp) - referenceResidual(p, l, t, x0, zm)) / (2 * eps);
  }
  return J;
}

double referenceNewton(const OptimalControlProblem& p, const ReferenceLayout& l, double t,
                       const Vec& x0, Vec& z, double tol, int max_iterations) {
  Vec F = referenceResidual(p, l, t, x0, z);
  for (int it = 0; it < max_iterations && F.norm() > tol; ++it) {
    const Mat J = referenceJacobian(p, l, t, x0, z);
    z -= J.partialPivLu().solve(F);
    F = referenceResidual(p, l, t, x0, z);
  }
  return F.norm();
}

}  // namespace fleetmpc::testing
