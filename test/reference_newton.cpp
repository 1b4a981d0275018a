#include "reference_newton.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <vector>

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

namespace {

// V(U) of the Euler roll-out from x0; with hu_all also H_u per stage (V's gradient over dtau),
// and with xs and ls the states X_1..X_N and costates Lambda_1..Lambda_N.
double singleShooting(const OptimalControlProblem& p, const ReferenceLayout& l, double t,
                      const Vec& x0, const Vec& U, Vec* hu_all, Vec* xs = nullptr,
                      Vec* ls = nullptr) {
  const int nx = l.nx, nu = l.nu, n = l.n;
  std::vector<Vec> X(n + 1, Vec(nx)), Lam(n + 1, Vec(nx));
  X[0] = x0;
  Vec dx(nx), hx(nx), hu(nu);
  double v = 0.0;
  for (int i = 0; i < n; ++i) {
    p.dynamics(X[i], U.segment(i * nu, nu), dx);
    v += l.dtau * p.stageCost(t + i * l.dtau, X[i], U.segment(i * nu, nu));
    X[i + 1] = X[i] + l.dtau * dx;
  }
  v += p.terminalCost(t + n * l.dtau, X[n]);
  if (!hu_all) return v;
  p.terminalGradient(t + n * l.dtau, X[n], Lam[n]);
  hu_all->resize(n * nu);
  for (int i = n - 1; i >= 0; --i) {
    p.hamiltonianGradient(t + i * l.dtau, X[i], U.segment(i * nu, nu), Lam[i + 1], hx, hu);
    hu_all->segment(i * nu, nu) = hu;
    if (i >= 1) Lam[i] = Lam[i + 1] + l.dtau * hx;
  }
  if (xs && ls) {
    for (int i = 1; i <= n; ++i) {
      xs->segment((i - 1) * nx, nx) = X[i];
      ls->segment((i - 1) * nx, nx) = Lam[i];
    }
  }
  return v;
}

}  // namespace

double referenceBoxStationaryPoint(const OptimalControlProblem& p, const ReferenceLayout& l,
                                   double t, const Vec& x0, Vec& z, double tol, int max_iterations,
                                   bool descent_only) {
  const int m = l.n * l.nu;
  Vec lo1(l.nu), hi1(l.nu);
  p.inputBox(lo1, hi1);
  Vec lo(m), hi(m);
  for (int i = 0; i < l.n; ++i) {
    lo.segment(i * l.nu, l.nu) = lo1;
    hi.segment(i * l.nu, l.nu) = hi1;
  }
  Vec U = z.head(m).cwiseMax(lo).cwiseMin(hi), g;
  double v = singleShooting(p, l, t, x0, U, &g);
  std::vector<int> free;
  auto freeSet = [&] {
    free.clear();
    for (int j = 0; j < m; ++j) {
      const bool held = (U[j] <= lo[j] && g[j] > 0.0) || (U[j] >= hi[j] && g[j] < 0.0);
      if (!held) free.push_back(j);
    }
  };
  auto freeNorm = [&] {
    double s = 0.0;
    for (int j : free) s += g[j] * g[j];
    return std::sqrt(s);
  };
  freeSet();
  for (int it = 0; it < max_iterations && freeNorm() > tol; ++it) {
    const int f = static_cast<int>(free.size());
    const double eps = 1e-6;
    Mat H(f, f);
    Vec gp, gm;
    for (int c = 0; c < f; ++c) {
      Vec up = U, um = U;
      up[free[c]] += eps;
      um[free[c]] -= eps;
      singleShooting(p, l, t, x0, up, &gp);
      singleShooting(p, l, t, x0, um, &gm);
      for (int r = 0; r < f; ++r) H(r, c) = (gp[free[r]] - gm[free[r]]) / (2 * eps);
    }
    Vec gf(f);
    for (int r = 0; r < f; ++r) gf[r] = g[free[r]];
    // Newton's step on the free block, kept where it lowers the free gradient's norm (as the
    // solver's first phase); else the descent step of the Hessian with its eigenvalues lifted,
    // kept by an Armijo test on V.
    const double norm = freeNorm();
    bool accepted = false;
    const Vec dn = -H.partialPivLu().solve(gf);
    for (double alpha = 1.0; !descent_only && alpha >= 1.0 / 32.0 && dn.allFinite(); alpha *= 0.5) {
      Vec d = Vec::Zero(m);
      for (int r = 0; r < f; ++r) d[free[r]] = dn[r];
      const Vec ut = (U + alpha * d).cwiseMax(lo).cwiseMin(hi);
      Vec gt;
      const double vt = singleShooting(p, l, t, x0, ut, &gt);
      const Vec Us = U, gs = g;
      U = ut;
      g = gt;
      freeSet();
      if (std::isfinite(vt) && freeNorm() < (1.0 - 1e-4 * alpha) * norm) {
        v = vt;
        accepted = true;
        break;
      }
      U = Us;
      g = gs;
      freeSet();
    }
    if (!accepted) {
      Eigen::SelfAdjointEigenSolver<Mat> eig(0.5 * (H + H.transpose()));
      const Vec lifted = eig.eigenvalues().cwiseMax(1e-8);
      const Vec df =
          -eig.eigenvectors() * (eig.eigenvectors().transpose() * gf).cwiseQuotient(lifted);
      Vec d = Vec::Zero(m);
      for (int r = 0; r < f; ++r) d[free[r]] = df[r];
      for (double alpha = 1.0; alpha > 1e-12; alpha *= 0.5) {
        const Vec ut = (U + alpha * d).cwiseMax(lo).cwiseMin(hi);
        const double vt = singleShooting(p, l, t, x0, ut, nullptr);
        if (std::isfinite(vt) && vt <= v + 1e-4 * l.dtau * g.dot(ut - U)) {
          U = ut;
          v = singleShooting(p, l, t, x0, U, &g);
          accepted = true;
          break;
        }
      }
    }
    freeSet();
    if (!accepted) break;
  }
  Vec xs(l.n * l.nx), ls(l.n * l.nx);
  singleShooting(p, l, t, x0, U, &g, &xs, &ls);
  freeSet();
  z << U, xs, ls;
  return freeNorm();
}

double referenceBoxMinimize(const OptimalControlProblem& p, const ReferenceLayout& l, double t,
                            const Vec& x0, Vec& z, double tol, int max_iterations) {
  const int m = l.n * l.nu;
  Vec lo1(l.nu), hi1(l.nu);
  p.inputBox(lo1, hi1);
  auto project = [&](Vec& u) {
    for (int j = 0; j < m; ++j) u[j] = std::clamp(u[j], lo1[j % l.nu], hi1[j % l.nu]);
  };
  double r = referenceBoxStationaryPoint(p, l, t, x0, z, tol, max_iterations);
  // Newton on the gradient's norm may end on a saddle of V (a plan straight at a symmetric
  // obstacle): leave it along the Hessian's negative-curvature direction, both ways, and keep
  // the lower minimum.
  for (int escape = 0; escape < 8 && std::isfinite(r); ++escape) {
    Vec d;
    const double lambda = referenceFreeCurvature(p, l, t, x0, z, &d);
    if (lambda >= -1e-6) break;
    const double v = referenceCost(p, l, t, x0, z);
    Vec best;
    double best_v = v, best_r = r;
    for (double side : {1.0, -1.0}) {
      for (double alpha = 1.0; alpha > 1e-3; alpha *= 0.5) {
        Vec zt = z;
        Vec u = z.head(m) + side * alpha * d;
        project(u);
        zt.head(m) = u;
        if (!(referenceCost(p, l, t, x0, zt) < v)) continue;
        // Downhill only from there: Newton on the gradient's norm would return to the saddle.
        const double rt = referenceBoxStationaryPoint(p, l, t, x0, zt, tol, max_iterations, true);
        const double vt = referenceCost(p, l, t, x0, zt);
        if (rt <= std::max(r, tol) && vt < best_v) {
          best = zt;
          best_v = vt;
          best_r = rt;
        }
        break;
      }
    }
    if (best.size() == 0) break;
    z = best;
    r = best_r;
  }
  return r;
}

double referenceCost(const OptimalControlProblem& p, const ReferenceLayout& l, double t,
                     const Vec& x0, const Vec& z) {
  return singleShooting(p, l, t, x0, z.head(l.n * l.nu), nullptr);
}

double referenceFreeCurvature(const OptimalControlProblem& p, const ReferenceLayout& l, double t,
                              const Vec& x0, const Vec& z, Vec* direction) {
  const int m = l.n * l.nu;
  Vec lo1(l.nu), hi1(l.nu);
  p.inputBox(lo1, hi1);
  const Vec U = z.head(m);
  Vec g;
  singleShooting(p, l, t, x0, U, &g);
  std::vector<int> free;
  for (int j = 0; j < m; ++j) {
    const double lo = lo1[j % l.nu], hi = hi1[j % l.nu];
    const bool held = (U[j] <= lo && g[j] > 0.0) || (U[j] >= hi && g[j] < 0.0);
    if (!held) free.push_back(j);
  }
  const int f = static_cast<int>(free.size());
  if (f == 0) return 0.0;
  Mat H(f, f);
  Vec gp, gm;
  const double eps = 1e-6;
  for (int c = 0; c < f; ++c) {
    Vec up = U, um = U;
    up[free[c]] += eps;
    um[free[c]] -= eps;
    singleShooting(p, l, t, x0, up, &gp);
    singleShooting(p, l, t, x0, um, &gm);
    for (int r = 0; r < f; ++r) H(r, c) = (gp[free[r]] - gm[free[r]]) / (2 * eps);
  }
  Eigen::SelfAdjointEigenSolver<Mat> eig(0.5 * (H + H.transpose()));
  if (direction) {
    *direction = Vec::Zero(m);
    for (int r = 0; r < f; ++r) (*direction)[free[r]] = eig.eigenvectors()(r, 0);
  }
  return eig.eigenvalues()[0];
}

}  // namespace fleetmpc::testing
