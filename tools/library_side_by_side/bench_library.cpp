// Times the public C/GMRES library's MultipleShootingCGMRESSolver::update on the problem of
// `fleetmpc bench` (ocp_fleet.hpp): one drone on the paper's square, or M drones on fleetmpc's
// antipodal circle. Settings as fleetmpc's: T = 1 s, N = 10, zeta = 10, dt = 0.1 s, fd step 1e-3.
// Usage: bench_library M KMAX UPDATES (M in {1, 2, 4, 10, 20}, KMAX in {6, 10}); under callgrind
// with --collect-atstart=no only the updates are counted. Built and run by
// tools/library_side_by_side.sh against a checkout of the library (not part of fleetmpc's build).
// SIG_B and DUMMY (environment) override the sigmoid's height and the dummy inputs' weight; TRACE
// prints every update's optimality error.
#include <valgrind/callgrind.h>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "cgmres/multiple_shooting_cgmres_solver.hpp"
#include "cgmres/zero_horizon_ocp_solver.hpp"
#include "ocp_fleet.hpp"

template <int M, int KMAX>
int run(int updates) {
  using OCP = cgmres::OCP_fleet<M>;
  OCP ocp;
  if (std::getenv("SIG_B")) ocp.sig_b = std::atof(std::getenv("SIG_B"));
  if (std::getenv("DUMMY")) ocp.dummy_weight.fill(std::atof(std::getenv("DUMMY")));
  cgmres::Horizon horizon(1.0);
  cgmres::SolverSettings settings;
  settings.sampling_time = 0.1;
  settings.zeta = 10;
  settings.finite_difference_epsilon = 1e-3;
  settings.max_iter = 50;
  settings.opterr_tol = 1e-6;
  settings.verbose_level = 0;
  settings.profile_solver = false;
  cgmres::Vector<OCP::nx> x;
  struct Step {
    double t;
    std::array<double, 3> p;
  };
  std::vector<Step> square = {{0.0, {-1, 1, 1}}, {8.4, {-1, -1, 1}}, {13.4, {1, -1, 1}},
                              {18.4, {1, 1, 1}}, {23.4, {1, -1, 1}}, {28.4, {0, 0, 1}}};
  const double radius = M < 2 ? 3.0 : std::max(3.0, 2.5 * 1.0 / (2.0 * std::sin(M_PI / M)));
  for (int i = 0; i < M; ++i) {
    if (M == 1) {
      x.template segment<6>(0) << -1, 1, 1, 0, 0, 0;
    } else {
      const double a = 2.0 * M_PI * i / M;
      x.template segment<6>(6 * i) << radius * std::cos(a), radius * std::sin(a), 1.5, 0, 0, 0;
      (*ocp.ref)[6 * i] = -radius * std::cos(a);
      (*ocp.ref)[6 * i + 1] = -radius * std::sin(a);
      (*ocp.ref)[6 * i + 2] = 1.5;
    }
  }
  const auto setSquareTarget = [&](double t) {
    if (M != 1) return;
    for (const Step& s : square)
      if (t >= s.t - 1e-9)
        for (int k = 0; k < 3; ++k) (*ocp.ref)[k] = s.p[k];
  };
  setSquareTarget(0.0);
  cgmres::ZeroHorizonOCPSolver<OCP, 1> init(ocp, settings);
  cgmres::Vector<OCP::nuc> uc0 = cgmres::Vector<OCP::nuc>::Constant(0.01);
  init.set_uc(uc0);
  init.solve(0.0, x);
  cgmres::MultipleShootingCGMRESSolver<OCP, 10, KMAX> mpc(ocp, horizon, settings);
  mpc.set_uc(init.ucopt());
  mpc.init_x_lmd(0.0, x);
  mpc.init_dummy_mu();
  std::vector<double> us;
  double t = 0.0;
  double last_err = 0.0;
  for (int k = 0; k < updates; ++k) {
    setSquareTarget(t);
    const auto t0 = std::chrono::steady_clock::now();
    CALLGRIND_TOGGLE_COLLECT;
    mpc.update(t, x);
    CALLGRIND_TOGGLE_COLLECT;
    const auto t1 = std::chrono::steady_clock::now();
    us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    cgmres::Vector<OCP::nu> u = mpc.uopt()[0];
    for (int i = 0; i < OCP::nu; ++i) u[i] = std::min(1.0, std::max(-1.0, u[i]));
    cgmres::Vector<OCP::nx> dx;
    for (int s = 0; s < 10; ++s) {  // the plant: 10 Euler sub-steps per period
      ocp.eval_f(t, x.data(), u.data(), dx.data());
      x += 0.01 * dx;
    }
    t += 0.1;
    last_err = mpc.optError();
    if (std::getenv("TRACE"))
      std::fprintf(stderr, "%d err %.3e x0 %.3f %.3f %.3f u %.3f %.3f %.3f %.3f\n", k, last_err,
                   x[0], x[1], x[2], u[0], u[1], u[2], u[3]);
  }
  std::vector<double> sorted = us;
  std::sort(sorted.begin(), sorted.end());
  const auto q = [&](double p) {
    return sorted[std::min<size_t>(sorted.size() - 1, p * sorted.size())];
  };
  double worst_pair = 1e9;
  for (int i = 0; i < M; ++i)
    for (int j = i + 1; j < M; ++j)
      worst_pair = std::min(worst_pair,
                            (x.template segment<3>(6 * i) - x.template segment<3>(6 * j)).norm());
  // A diverged run's NaN is not JSON: null.
  const auto num = [](double v) {
    char text[32];
    if (!std::isfinite(v)) return std::string("null");
    std::snprintf(text, sizeof text, "%.6g", v);
    return std::string(text);
  };
  std::printf(
      "{\"library\": true, \"drones\": %d, \"kmax\": %d, \"updates\": %d, \"solve_us\": "
      "{\"median\": %.3f, \"p99\": %.3f, \"max\": %.3f}, \"opt_error\": %s, "
      "\"x0\": [%s, %s, %s], \"final_min_pair\": %s}\n",
      M, KMAX, updates, q(0.5), q(0.99), sorted.back(), num(last_err).c_str(), num(x[0]).c_str(),
      num(x[1]).c_str(), num(x[2]).c_str(), num(M > 1 ? worst_pair : 0.0).c_str());
  return 0;
}

int main(int argc, char** argv) {
  if (argc < 4) {
    std::fprintf(stderr, "usage: bench_library M KMAX UPDATES\n");
    return 2;
  }
  const int m = std::atoi(argv[1]), kmax = std::atoi(argv[2]), n = std::atoi(argv[3]);
  using Run = int (*)(int);
  struct Case {
    int m, kmax;
    Run run;
  };
  // The solver's sizes are template arguments: one instance per case.
  static const Case cases[] = {{1, 10, run<1, 10>},   {1, 6, run<1, 6>},     {2, 10, run<2, 10>},
                               {4, 10, run<4, 10>},   {10, 10, run<10, 10>}, {10, 6, run<10, 6>},
                               {20, 10, run<20, 10>}, {20, 6, run<20, 6>}};
  for (const Case& c : cases) {
    if (c.m == m && c.kmax == kmax) return c.run(n);
  }
  std::fprintf(stderr, "unsupported M %d kmax %d\n", m, kmax);
  return 2;
}
