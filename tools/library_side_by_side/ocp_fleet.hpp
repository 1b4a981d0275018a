// The stacked fleet problem of fleetmpc's `bench --drones M --no-bias` for the public C/GMRES
// library (autogenu-jupyter): M velocity-command drones (paper eq. 3), tracking q, r, qf, input
// box +-1 through the library's dummy inputs, one sigmoid (paper eq. 13) per pair of drones, every
// pair evaluated. Hand-written derivatives. Outside fleetmpc's repository: a benchmark harness.
#pragma once
#include <array>
#include <cmath>
#include <iostream>
#include <memory>
#include "cgmres/detail/macros.hpp"
#include "cgmres/types.hpp"

namespace cgmres {

template <int M>
class OCP_fleet {
 public:
  static constexpr int nx = 6 * M;
  static constexpr int nu = 4 * M;
  static constexpr int nc = 0;
  static constexpr int nh = 0;
  static constexpr int nuc = nu + nc;
  static constexpr int nub = nu;

  double a_z = 0.0, b_z = 1.0, a_psi = 0.0, b_psi = 1.6, a_f = -0.5092, b_f = 1.458, a_s = -0.5092,
         b_s = 1.458;
  std::array<double, 6> q = {1, 1, 1, 1, 0, 0};
  std::array<double, 6> qf = {1, 1, 1, 1, 0, 0};
  std::array<double, 4> r = {1, 1, 1, 1};
  double sig_a = 3, sig_b = 30, sig_d = 1;
  // Shared with the solver's copy of the OCP (the library's external-reference pattern).
  std::shared_ptr<std::array<double, nx>> ref = std::make_shared<std::array<double, nx>>();

  static constexpr std::array<int, nub> ubound_indices = [] {
    std::array<int, nub> a{};
    for (int i = 0; i < nub; ++i) a[i] = i;
    return a;
  }();
  std::array<double, nub> umin = [] {
    std::array<double, nub> a{};
    a.fill(-1.0);
    return a;
  }();
  std::array<double, nub> umax = [] {
    std::array<double, nub> a{};
    a.fill(1.0);
    return a;
  }();
  std::array<double, nub> dummy_weight = [] {
    std::array<double, nub> a{};
    a.fill(0.1);
    return a;
  }();

  void disp(std::ostream& os) const { os << "OCP_fleet<" << M << ">" << std::endl; }
  friend std::ostream& operator<<(std::ostream& os, const OCP_fleet& ocp) {
    ocp.disp(os);
    return os;
  }
  void synchronize() {}

  void eval_f(const double, const double* x, const double* u, double* dx) const {
    for (int i = 0; i < M; ++i) {
      const double* xi = x + 6 * i;
      const double* ui = u + 4 * i;
      double* d = dx + 6 * i;
      const double c = std::cos(xi[3]), s = std::sin(xi[3]);
      d[0] = xi[4] * c - xi[5] * s;
      d[1] = xi[4] * s + xi[5] * c;
      d[2] = a_z * xi[2] + b_z * ui[2];
      d[3] = a_psi * xi[3] + b_psi * ui[3];
      d[4] = a_f * xi[4] + b_f * ui[0];
      d[5] = a_s * xi[5] + b_s * ui[1];
    }
  }
  void eval_phix(const double, const double* x, double* phix) const {
    for (int i = 0; i < M; ++i)
      for (int k = 0; k < 6; ++k) phix[6 * i + k] = qf[k] * (x[6 * i + k] - (*ref)[6 * i + k]);
  }
  void eval_hx(const double, const double* x, const double* u, const double* lmd,
               double* hx) const {
    (void)u;
    for (int i = 0; i < M; ++i) {
      const double* xi = x + 6 * i;
      const double* l = lmd + 6 * i;
      double* h = hx + 6 * i;
      const double c = std::cos(xi[3]), s = std::sin(xi[3]);
      for (int k = 0; k < 6; ++k) h[k] = q[k] * (xi[k] - (*ref)[6 * i + k]);
      h[2] += l[2] * a_z;
      h[3] += l[0] * (-xi[4] * s - xi[5] * c) + l[1] * (xi[4] * c - xi[5] * s) + l[3] * a_psi;
      h[4] += l[0] * c + l[1] * s + l[4] * a_f;
      h[5] += -l[0] * s + l[1] * c + l[5] * a_s;
    }
    // b / (1 + exp(-a (d^2 - r^2))) per pair: d/dr2 = -a b E / (1 + E)^2, E = exp(a (r^2 - d^2)).
    for (int i = 0; i < M; ++i) {
      for (int j = i + 1; j < M; ++j) {
        const double dxp = x[6 * i] - x[6 * j], dyp = x[6 * i + 1] - x[6 * j + 1],
                     dzp = x[6 * i + 2] - x[6 * j + 2];
        const double r2 = dxp * dxp + dyp * dyp + dzp * dzp;
        // e/(1+e)^2 is symmetric in e -> 1/e: the form whose exponential stays finite far away.
        const double e = std::exp(sig_a * (sig_d * sig_d - r2));
        const double g = 2.0 * (-sig_a * sig_b * e / ((1 + e) * (1 + e)));
        hx[6 * i] += g * dxp;
        hx[6 * i + 1] += g * dyp;
        hx[6 * i + 2] += g * dzp;
        hx[6 * j] -= g * dxp;
        hx[6 * j + 1] -= g * dyp;
        hx[6 * j + 2] -= g * dzp;
      }
    }
  }
  void eval_hu(const double, const double* x, const double* u, const double* lmd,
               double* hu) const {
    (void)x;
    for (int i = 0; i < M; ++i) {
      const double* ui = u + 4 * i;
      const double* l = lmd + 6 * i;
      double* h = hu + 4 * i;
      h[0] = r[0] * ui[0] + l[4] * b_f;
      h[1] = r[1] * ui[1] + l[5] * b_s;
      h[2] = r[2] * ui[2] + l[2] * b_z;
      h[3] = r[3] * ui[3] + l[3] * b_psi;
    }
  }

  template <typename V1, typename V2, typename V3>
  void eval_f(const double t, const MatrixBase<V1>& x, const MatrixBase<V2>& u,
              const MatrixBase<V3>& dx) const {
    eval_f(t, x.derived().data(), u.derived().data(), CGMRES_EIGEN_CONST_CAST(V3, dx).data());
  }
  template <typename V1, typename V2>
  void eval_phix(const double t, const MatrixBase<V1>& x, const MatrixBase<V2>& phix) const {
    eval_phix(t, x.derived().data(), CGMRES_EIGEN_CONST_CAST(V2, phix).data());
  }
  template <typename V1, typename V2, typename V3, typename V4>
  void eval_hx(const double t, const MatrixBase<V1>& x, const MatrixBase<V2>& uc,
               const MatrixBase<V3>& lmd, const MatrixBase<V4>& hx) const {
    eval_hx(t, x.derived().data(), uc.derived().data(), lmd.derived().data(),
            CGMRES_EIGEN_CONST_CAST(V4, hx).data());
  }
  template <typename V1, typename V2, typename V3, typename V4>
  void eval_hu(const double t, const MatrixBase<V1>& x, const MatrixBase<V2>& uc,
               const MatrixBase<V3>& lmd, const MatrixBase<V4>& hu) const {
    eval_hu(t, x.derived().data(), uc.derived().data(), lmd.derived().data(),
            CGMRES_EIGEN_CONST_CAST(V4, hu).data());
  }
};

}  // namespace cgmres
