// Hand-written derivatives against central differences: the model and every cost term type.
#include <gtest/gtest.h>

#include <functional>
#include <limits>
#include <random>
#include <vector>

#include "fleetmpc/core/batch_math.hpp"
#include "fleetmpc/core/cost_terms.hpp"
#include "fleetmpc/core/ocp.hpp"
#include "fleetmpc/core/saturated_input_model.hpp"
#include "fleetmpc/core/velocity_drone_model.hpp"

namespace fleetmpc {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

constexpr double kStep = 1e-6;
// Central differences with step 1e-6 are accurate to ~1e-9 absolute for these smooth functions;
// 1e-6 relative (with a floor of 1e-7 absolute for near-zero entries) is the bound.
void expectClose(const Vec& analytic, const Vec& numeric, const std::string& what) {
  for (Eigen::Index i = 0; i < analytic.size(); ++i) {
    const double scale = std::max(1e-1, std::abs(numeric[i]));
    EXPECT_NEAR(analytic[i], numeric[i], 1e-6 * scale) << what << " entry " << i;
  }
}

Vec centralGradient(const std::function<double(const Vec&)>& f, const Vec& x) {
  Vec g(x.size());
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    Vec xp = x, xm = x;
    xp[i] += kStep;
    xm[i] -= kStep;
    g[i] = (f(xp) - f(xm)) / (2 * kStep);
  }
  return g;
}

/// Central-difference Jacobians of a model's f with respect to x (wrt_x) or u.
Mat numericJacobian(const DynamicsModel& model, const Vec& x, const Vec& u, bool wrt_x) {
  const Vec& z = wrt_x ? x : u;
  Mat J(model.nx(), z.size());
  Vec fp(model.nx()), fm(model.nx());
  for (Eigen::Index j = 0; j < z.size(); ++j) {
    Vec zp = z, zm = z;
    zp[j] += kStep;
    zm[j] -= kStep;
    model.f(wrt_x ? zp : x, wrt_x ? u : zp, fp);
    model.f(wrt_x ? zm : x, wrt_x ? u : zm, fm);
    J.col(j) = (fp - fm) / (2 * kStep);
  }
  return J;
}

TEST(VelocityDroneModel, JacobiansMatchCentralDifferences) {
  // Given a model with non-default parameters (so that every coefficient is exercised)
  VelocityDroneParams p;
  p.a_z = -0.3;
  p.a_psi = -0.1;
  const VelocityDroneModel model(p);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> uni(-2.0, 2.0);
  for (int trial = 0; trial < 20; ++trial) {
    Vec x(6), u(4), lambda(6);
    for (auto* v : {&x, &u, &lambda}) {
      for (Eigen::Index i = 0; i < v->size(); ++i) (*v)[i] = uni(rng);
    }
    // When the Jacobians and the vector-Jacobian products are evaluated
    Mat fx(6, 6), fu(6, 4);
    model.jacobians(x, u, fx, fu);
    Mat fx_num = numericJacobian(model, x, u, true), fu_num = numericJacobian(model, x, u, false);
    // (NaN first: vjp() must write every entry, the Hamiltonian's gradient starts from it)
    Vec hx = Vec::Constant(6, kNaN), hu = Vec::Constant(4, kNaN);
    model.vjp(x, u, lambda, hx, hu);
    // Then they agree with central differences
    expectClose(Eigen::Map<Vec>(fx.data(), 36), Eigen::Map<Vec>(fx_num.data(), 36), "fx");
    expectClose(Eigen::Map<Vec>(fu.data(), 24), Eigen::Map<Vec>(fu_num.data(), 24), "fu");
    expectClose(hx, fx.transpose() * lambda, "f_x' lambda");
    expectClose(hu, fu.transpose() * lambda, "f_u' lambda");
  }
}

TEST(VelocityDroneModel, UsesTheSignOfEquation3ForSidewardInput) {
  const VelocityDroneModel model;
  Vec x = Vec::Zero(6), u = Vec::Zero(4), dx(6);
  u[VelocityDroneModel::kUs] = 1.0;
  model.f(x, u, dx);
  EXPECT_DOUBLE_EQ(dx[VelocityDroneModel::kVy], 1.458);  // positive u_s accelerates to the left
}

TEST(SaturatedInputModel, JacobiansMatchCentralDifferencesInsideKneeAndTail) {
  const auto inner = std::make_shared<VelocityDroneModel>();
  const SaturatedInputModel model(inner, Vec4(-1, -1, -0.5, -2), Vec4(1, 1, 1.5, 2), 0.8);
  Vec x(6), lambda(6);
  x << 0.3, -0.2, 1.0, 0.4, 0.5, -0.3;
  lambda << 1, -2, 0.5, 0.3, -0.7, 1.1;
  for (const Vec4& w :
       {Vec4(0.1, -0.3, 0.2, 0.5), Vec4(0.85, -0.95, 1.3, -1.9), Vec4(2.5, -3, 4, -5)}) {
    Mat fx(6, 6), fw(6, 4);
    model.jacobians(x, w, fx, fw);
    const Mat fw_num = numericJacobian(model, x, Vec(w), false);
    expectClose(Eigen::Map<Vec>(fw.data(), 24), Eigen::Map<const Vec>(fw_num.data(), 24), "fw");
    Vec hx = Vec::Constant(6, kNaN), hw = Vec::Constant(4, kNaN);
    model.vjp(x, w, lambda, hx, hw);
    expectClose(hw, fw.transpose() * lambda, "f_w' lambda");
    expectClose(hx, fx.transpose() * lambda, "f_x' lambda");
    // The command always lies inside the box.
    Vec4 u;
    model.applyToInputs(w, u);
    EXPECT_TRUE((u.array() <= Eigen::Array4d(1, 1, 1.5, 2)).all() &&
                (u.array() >= Eigen::Array4d(-1, -1, -0.5, -2)).all());
  }
}

TEST(DynamicsModel, CachedPathEqualsPlainPath) {
  // The solver's roll-outs pass the cos/sin cache from fKernel to vjpKernel; the derivative
  // tests check f/vjp (no cache): they must agree.
  const auto drone = std::make_shared<VelocityDroneModel>();
  const SaturatedInputModel saturated(drone, -Vec4::Ones(), Vec4::Ones());
  Vec x(6), u(4), lambda(6);
  x << 0.3, -0.2, 1.0, 2.4, 0.5, -0.3;
  u << 0.95, -0.4, 1.7, 0.1;
  lambda << 1, -2, 0.5, 0.3, -0.7, 1.1;
  for (const DynamicsModel* m : {static_cast<const DynamicsModel*>(drone.get()),
                                 static_cast<const DynamicsModel*>(&saturated)}) {
    SCOPED_TRACE(m->name());
    std::vector<double> cache(m->dataSize());
    Vec dx(6), dx_cached(6), hx = Vec::Zero(6), hu = Vec::Zero(4), hx_c = Vec::Zero(6),
                             hu_c = Vec::Zero(4);
    m->f(x, u, dx);
    m->fKernel(x.data(), u.data(), dx_cached.data(), cache.data());
    m->vjp(x, u, lambda, hx, hu);
    m->vjpKernel(x.data(), u.data(), lambda.data(), hx_c.data(), hu_c.data(), cache.data());
    EXPECT_EQ(dx, dx_cached);
    EXPECT_EQ(hx, hx_c);
    EXPECT_EQ(hu, hu_c);
  }
}

TEST(DynamicsModel, RefWrappersRejectWrongSizesNamingTheArgument) {
  // The kernels take raw pointers; the Ref wrappers for tests and tools check the sizes instead.
  const auto drone = std::make_shared<VelocityDroneModel>();
  Vec x5(5), x6 = Vec::Zero(6), u3(3), u4 = Vec::Zero(4), dx6(6), hx6 = Vec::Zero(6),
             hu4 = Vec::Zero(4);
  auto message = [](auto&& call) {
    try {
      call();
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no exception");
  };
  EXPECT_EQ(message([&] { drone->f(x5, u4, dx6); }),
            "VelocityDroneModel: x must have 6 entries, got 5");
  EXPECT_EQ(message([&] { drone->vjp(x6, u3, x6, hx6, hu4); }),
            "VelocityDroneModel: u must have 4 entries, got 3");
  OptimalControlProblem problem;
  problem.addBlock(drone);
  problem.addBlock(std::make_shared<ConstantVelocityPoint>());
  Vec x12 = Vec::Zero(12), dx12(12), hx12(12);
  EXPECT_EQ(message([&] { problem.dynamics(x6, u4, dx12); }),
            "OptimalControlProblem: x must have 12 entries, got 6");
  EXPECT_EQ(message([&] { problem.hamiltonianGradient(0.0, x12, u4, x12, hx12, u3); }),
            "OptimalControlProblem: hu must have 4 entries, got 3");
  EXPECT_EQ(message([&] { problem.dynamics(x12, u4, dx12); }), "no exception");
}

TEST(ConstantVelocityPoint, JacobiansMatchCentralDifferences) {
  const ConstantVelocityPoint model;
  Vec x(6);
  x << 0.1, -0.2, 1.0, 0.3, 0.2, -0.1;
  Vec u(0), lambda(6);
  lambda << 1, 2, 3, 4, 5, 6;
  Mat fx(6, 6), fu(6, 0);
  model.jacobians(x, u, fx, fu);
  Vec hx = Vec::Constant(6, kNaN), hu(0);
  model.vjp(x, u, lambda, hx, hu);
  expectClose(hx, fx.transpose() * lambda, "f_x' lambda");
  const Mat fx_num = numericJacobian(model, x, u, true);
  expectClose(Eigen::Map<Vec>(fx.data(), 36), Eigen::Map<const Vec>(fx_num.data(), 36), "fx");
}

// Every cost term type, at points that exercise its branches. A new term type must be added here.
struct TermCase {
  std::string name;
  CostTermPtr term;
  Vec x, u;
};

std::vector<TermCase> allTermCases() {
  std::vector<TermCase> cases;
  const int nx = 12, nu = 4;  // a drone (6) and an obstacle carried as states (6)
  Vec x(nx), u(nu);
  x << 0.3, -0.4, 1.2, 3.0, 0.5, -0.2, 0.1, 0.2, 1.1, 0.0, 0.0, 0.0;
  u << 0.2, -0.5, 0.1, 0.7;
  Vec6 q;
  q << 1, 2, 3, 4, 0.5, 0.1;
  Vec4 r(1, 2, 3, 4);
  auto tracking = std::make_shared<QuadraticTrackingCost>(0, 0, q, r, 2 * q, 3);
  Vec6 target;
  target << 1.0, 0.5, 1.0, -3.0, 0.0, 0.0;  // yaw error wraps across pi
  tracking->setTarget(target);
  cases.push_back({"QuadraticTrackingCost", tracking, x, u});

  const Vec4 umin(-1, -1, -0.5, -2), umax(1, 1, 1.5, 2);
  auto bounds = std::make_shared<InputBoundCost>(0, umin, umax);
  cases.push_back({"InputBoundCost interior", bounds, x, u});
  Vec u_edge(4);
  u_edge << 0.9999, -1.2, 1.499, -2.5;  // the barrier's edge and its quadratic continuation
  cases.push_back({"InputBoundCost saturated", bounds, x, u_edge});

  // Sizes other than the drone's (6 states, 4 inputs) take the run-time-size kernels.
  Vec q3(3), r2(2), target3(3);
  q3 << 1, 2, 3;
  r2 << 0.5, 2;
  target3 << 0.0, -3.0, 1.0;  // the yaw (index 1) error 3.2 wraps
  auto tracking3 = std::make_shared<QuadraticTrackingCost>(6, 1, q3, r2, 3 * q3, 1);
  tracking3->setTarget(target3);
  cases.push_back({"QuadraticTrackingCost run-time sizes", tracking3, x, u});
  auto bounds3 = std::make_shared<InputBoundCost>(1, -Vec3::Ones(), Vec3::Ones());
  cases.push_back({"InputBoundCost run-time size", bounds3, x, u});
  cases.push_back({"InputBoundCost run-time size saturated", bounds3, x, u_edge});

  SigmoidParams sp;
  cases.push_back(
      {"SigmoidAvoidanceCost states", SigmoidAvoidanceCost::betweenStates(0, 6, sp), x, u});
  cases.push_back({"SigmoidAvoidanceCost point",
                   SigmoidAvoidanceCost::toPoint(0, Vec3(0.5, 0.0, 1.0), sp), x, u});

  // The drone's position is (0.3, -0.4, 1.2); the knee is at 0.1 m outside the box.
  auto wall = [](const Vec3& lo, const Vec3& hi) {
    return std::make_shared<BoxWallCost>(0, lo, hi, 50.0, 0.1);
  };
  cases.push_back({"BoxWallCost inside", wall(Vec3(-1, -1, 0.3), Vec3(1, 1, 3)), x, u});
  cases.push_back({"BoxWallCost near the wall (inside the knee)",
                   wall(Vec3(-1, -1, 1.25), Vec3(0.27, 1, 3)), x, u});
  cases.push_back({"BoxWallCost at the knee", wall(Vec3(-1, -1, 1.3), Vec3(1, 1, 3)), x, u});
  cases.push_back(
      {"BoxWallCost outside (beyond the knee)", wall(Vec3(-1, 0.0, -1), Vec3(1, 1, 0.9)), x, u});
  cases.push_back({"BoxWallCost at the obstacle's offset",
                   std::make_shared<BoxWallCost>(6, Vec3(0.2, 0.25, 1.5), Vec3(1, 1, 3), 7.0), x,
                   u});
  return cases;
}

TEST(CostTerms, GradientsMatchCentralDifferences) {
  for (const TermCase& c : allTermCases()) {
    SCOPED_TRACE(c.name);
    EXPECT_NO_THROW(c.term->checkSizes(int(c.x.size()), int(c.u.size())));
    EXPECT_THROW(c.term->checkSizes(2, 1), std::invalid_argument);  // reaches past the stage
    Vec gx = Vec::Zero(c.x.size()), gu = Vec::Zero(c.u.size());
    c.term->addGradient(0.0, c.x, c.u, gx, gu);
    const Vec gx_num =
        centralGradient([&](const Vec& x) { return c.term->value(0.0, x, c.u); }, c.x);
    const Vec gu_num =
        centralGradient([&](const Vec& u) { return c.term->value(0.0, c.x, u); }, c.u);
    expectClose(gx, gx_num, c.name + " d/dx");
    expectClose(gu, gu_num, c.name + " d/du");
    if (c.term->hasTerminal()) {
      Vec gt = Vec::Zero(c.x.size());
      c.term->addTerminalGradient(0.0, c.x, gt);
      expectClose(gt,
                  centralGradient([&](const Vec& x) { return c.term->terminalValue(0.0, x); }, c.x),
                  c.name + " terminal");
    }
  }
}

TEST(BoxWallCost, ZeroInsideAndGrowsOutsideEachFace) {
  const BoxWallCost wall(0, Vec3(-1, -2, 0.3), Vec3(1, 2, 3), 100.0, 0.1);
  Vec x = Vec::Zero(6), u = Vec::Zero(4);
  const Vec3 inside[] = {Vec3(0, 0, 1), Vec3(-1, -2, 0.3), Vec3(1, 2, 3)};  // faces included
  for (const Vec3& p : inside) {
    x.head<3>() = p;
    Vec gx = Vec::Zero(6), gu = Vec::Zero(4);
    wall.addGradient(0.0, x, u, gx, gu);
    EXPECT_EQ(wall.value(0.0, x, u), 0.0);
    EXPECT_EQ(gx, Vec::Zero(6));
  }
  // Below the floor by 0.5 m (beyond the knee): w (v^2 - k v + k^2 / 3), pushed up by w (2 v - k).
  x.head<3>() = Vec3(0, 0, -0.2);
  Vec gx = Vec::Zero(6), gu = Vec::Zero(4);
  wall.addGradient(0.0, x, u, gx, gu);
  EXPECT_NEAR(wall.value(0.0, x, u), 100.0 * (0.25 - 0.05 + 0.01 / 3.0), 1e-12);
  EXPECT_NEAR(gx[2], -100.0 * (1.0 - 0.1), 1e-12);  // the descent direction -g points up
  // Beyond max x by 0.05 m (inside the knee): w v^3 / (3 k).
  x.head<3>() = Vec3(1.05, 0, 1);
  EXPECT_NEAR(wall.value(0.0, x, u), 100.0 * 0.05 * 0.05 * 0.05 / 0.3, 1e-12);
  EXPECT_THROW(BoxWallCost(0, Vec3(1, 0, 0), Vec3(0, 1, 1), 1.0), std::invalid_argument);
  EXPECT_THROW(BoxWallCost(0, Vec3::Zero(), Vec3::Ones(), 0.0), std::invalid_argument);
}

TEST(InputBoundCost, EliminatedDummyAndMultiplierSatisfyThePaperConditions) {
  // Given the paper's constraint C = (u - ubar)^2 + v^2 - rho^2 = 0 and dH/dv = -r + 2 mu v = 0
  InputBoundSettings s;
  const InputBoundCost bounds(0, Vec4::Constant(-1), Vec4::Constant(1), s);
  for (double u : {-0.9, -0.3, 0.0, 0.5, 0.95}) {
    const double v = bounds.dummy(0, u), mu = bounds.multiplier(0, u);
    EXPECT_NEAR(u * u + v * v - 1.0, 0.0, 1e-12) << u;
    EXPECT_NEAR(-s.r_slack + 2 * mu * v, 0.0, 1e-15) << u;
  }
  // Beyond the floor the dummy stays bounded away from zero and the multiplier finite.
  EXPECT_GE(bounds.dummy(0, 1.0), s.dummy_floor * 0.5);
  EXPECT_TRUE(std::isfinite(bounds.multiplier(0, 1.5)));
}

TEST(Sigmoid, MatchesEquation13AndIsSafeFarAndDeep) {
  SigmoidParams p;  // a = 6, b = 3, d = 1
  double v, dv;
  sigmoidOfSquaredDistance(p, 1.0, &v, &dv);
  EXPECT_DOUBLE_EQ(v, 1.5);  // at the keep-out distance: b / 2
  sigmoidOfSquaredDistance(p, 9.0, &v, &dv);
  EXPECT_NEAR(v, 3.0 * std::exp(-48.0), 1e-25);  // 3 m apart: b e^-48 (docs/design.md)
  sigmoidOfSquaredDistance(p, 1e6, &v, &dv);
  EXPECT_EQ(v, 0.0);
  EXPECT_EQ(dv, 0.0);
  sigmoidOfSquaredDistance(p, -1e6, &v, &dv);  // never NaN, even for nonsense input
  EXPECT_TRUE(std::isfinite(v) && std::isfinite(dv));
}

TEST(Validation, SettersAndConstructorsNameTheFieldAndAcceptValidInput) {
  EXPECT_NO_THROW(VelocityDroneModel(VelocityDroneParams{}));
  VelocityDroneParams bad;
  bad.b_f = std::nan("");
  try {
    VelocityDroneModel m(bad);
    FAIL() << "expected an exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("b_f"), std::string::npos) << e.what();
  }
  SigmoidParams sp;
  EXPECT_NO_THROW(sp.validate());
  sp.d = -1;
  EXPECT_THROW(sp.validate(), std::invalid_argument);
  InputBoundSettings ib;
  EXPECT_NO_THROW(ib.validate());
  ib.dummy_floor = 1.5;
  EXPECT_THROW(ib.validate(), std::invalid_argument);
  EXPECT_THROW(InputBoundCost(0, Vec4::Constant(1), Vec4::Constant(-1)), std::invalid_argument);
}

TEST(LogisticBatch, EqualsTheScalarLogisticAndDoesNotDependOnTheLane) {
  // Given exponents from deep inside (s = a (d^2 - r2) large) to far away (very negative),
  // 0 exactly, and a count that is not a multiple of four
  std::vector<double> s;
  for (double v = -800.0; v <= 800.0; v += 7.3) s.push_back(v);
  for (double v = -3.0; v <= 3.0; v += 0.01) s.push_back(v);
  s.push_back(0.0);
  const int n = static_cast<int>(s.size());
  ASSERT_NE(n % 4, 0);
  std::vector<double> sigma(n), one_minus(n);
  // When the batch is evaluated
  logisticBatch(s.data(), sigma.data(), one_minus.data(), n);
  // Then each pair equals the scalar logistic (d = 1, a = 1: r2 = 1 - s, whose rounding moves s
  // by an ulp) to a few ulp, both
  // stay finite in [0, 1], and they add up to one
  for (int k = 0; k < n; ++k) {
    double ref_sigma, ref_one_minus;
    logisticOfSquaredDistance(1.0, 1.0, 1.0 - s[k], &ref_sigma, &ref_one_minus);
    EXPECT_NEAR(sigma[k], ref_sigma, 1e-15 * ref_sigma + 1e-300) << "s = " << s[k];
    EXPECT_NEAR(one_minus[k], ref_one_minus, 1e-15 * ref_one_minus + 1e-300) << "s = " << s[k];
    EXPECT_TRUE(sigma[k] >= 0.0 && sigma[k] <= 1.0);
    EXPECT_NEAR(sigma[k] + one_minus[k], 1.0, 1e-15);
  }
  // And a value does not change with its position in the batch (shifted by one, one at a time)
  std::vector<double> shifted_sigma(n), shifted_one_minus(n);
  logisticBatch(s.data() + 1, shifted_sigma.data(), shifted_one_minus.data(), n - 1);
  for (int k = 1; k < n; ++k) EXPECT_EQ(shifted_sigma[k - 1], sigma[k]);
  for (int k : {0, 5, n - 1}) {
    double one, one_m;
    logisticBatch(&s[k], &one, &one_m, 1);
    EXPECT_EQ(one, sigma[k]);
    EXPECT_EQ(one_m, one_minus[k]);
  }
}

#if defined(__AVX2__)
TEST(LogisticSlope4, EqualsSigmaTimesOneMinusSigmaOfTheScalarLogistic) {
  // Given exponents over the whole range the map term meets (both signs; beyond +-708 the table-
  // free exp clamps), including 0 and values between the exp's reduction intervals
  std::vector<double> s;
  for (double v = -800.0; v <= 800.0; v += 0.37) s.push_back(v);
  for (double v = -3.0; v <= 3.0; v += 1e-3) s.push_back(v);
  s.push_back(0.0);
  s.resize(s.size() & ~std::size_t(3));
  for (std::size_t k = 0; k < s.size(); k += 4) {
    // When four lanes are evaluated at once
    alignas(32) double out[4], th[4];
    _mm256_store_pd(out, logisticSlope4(_mm256_loadu_pd(&s[k])));
    __m256d tanh_half;
    alignas(32) double both[4];
    _mm256_store_pd(both, logisticSlope4(_mm256_loadu_pd(&s[k]), &tanh_half));
    _mm256_store_pd(th, tanh_half);
    for (int l = 0; l < 4; ++l) {
      // Then each lane is sigma (1 - sigma) from std::exp to 1e-15 relative (a few ulp: the
      // exps round differently), and never negative
      const double z = std::exp(-std::abs(s[k + l])), ref = z / ((1.0 + z) * (1.0 + z));
      if (std::abs(s[k + l]) < 708.0) {
        EXPECT_NEAR(out[l], ref, 1e-15 * ref + 1e-300) << "s = " << s[k + l];
      } else {  // clamped at exp(-708) = 3.3e-308: zero to any tolerance a gradient has
        EXPECT_LE(out[l], 4e-308) << "s = " << s[k + l];
      }
      EXPECT_GE(out[l], 0.0);
      // And the overload with tanh(s / 2) (the slope's derivative) gives the same slope
      EXPECT_EQ(both[l], out[l]);
      EXPECT_NEAR(th[l], std::tanh(0.5 * s[k + l]), 5e-16) << "s = " << s[k + l];  // 2 ulp of 1
    }
  }
  // And NaN stays NaN (a NaN position must not come out as a finite gradient)
  alignas(32) double out[4];
  _mm256_store_pd(out, logisticSlope4(_mm256_setr_pd(std::nan(""), 1.0, -1.0, 0.0)));
  EXPECT_TRUE(std::isnan(out[0]));
  EXPECT_DOUBLE_EQ(out[3], 0.25);
}
#endif

TEST(SinCosBatch, EqualsTheScalarFunctionsAndDoesNotDependOnTheLane) {
  // Given yaw angles over several turns, an odd count
  std::vector<double> a;
  for (double v = -12.0; v <= 12.0; v += 0.0137) a.push_back(v);
  if (a.size() % 4 == 0) a.push_back(0.5);
  const int n = static_cast<int>(a.size());
  ASSERT_NE(n % 4, 0);
  std::vector<double> s(n), c(n), s1(n), c1(n);
  // When their sines and cosines are computed as one batch, and shifted by one
  sinCosBatch(a.data(), s.data(), c.data(), n);
  sinCosBatch(a.data() + 1, s1.data(), c1.data(), n - 1);
  // Then they equal std::sin and std::cos to a few ulp, and a value does not depend on its lane
  for (int k = 0; k < n; ++k) {
    EXPECT_NEAR(s[k], std::sin(a[k]), 1e-15) << a[k];
    EXPECT_NEAR(c[k], std::cos(a[k]), 1e-15) << a[k];
    if (k >= 1) {
      EXPECT_EQ(s1[k - 1], s[k]);
      EXPECT_EQ(c1[k - 1], c[k]);
    }
  }
}

TEST(SinCos, WithinOneUlpOfTheLibraryOverTurnsAndAtTheQuadrantEdges) {
  // Given angles over many turns, every multiple of pi/4 up to 1e4 and its neighbours, values
  // past the reduction's range and non-finite ones
  std::vector<double> a;
  for (double v = -100.0; v <= 100.0; v += 0.001237) a.push_back(v);
  for (int k = -12732; k <= 12732; ++k) {
    const double edge = k * 0.78539816339744830962;
    a.insert(a.end(), {edge, std::nextafter(edge, 1e9), std::nextafter(edge, -1e9)});
  }
  a.insert(a.end(), {0.0, -0.0, 1e-300, -1e-300, 99999.9, -99999.9, 1e5, 2e5, 1e300});
  // When sinCos computes them
  int checked = 0;
  for (const double x : a) {
    double s = 0.0, c = 0.0;
    sinCos(x, &s, &c);
    // Then each is within one ulp of glibc's (correctly rounded in this range: 0.5 ulp)
    const double ls = std::sin(x), lc = std::cos(x);
    ASSERT_LE(std::abs(s - ls), std::abs(std::nextafter(ls, 2.0) - ls)) << x;
    ASSERT_LE(std::abs(c - lc), std::abs(std::nextafter(lc, 2.0) - lc)) << x;
    ++checked;
  }
  EXPECT_GT(checked, 200000);
  // And NaN and infinities give NaN, as the library's
  for (const double x : {std::nan(""), std::numeric_limits<double>::infinity(),
                         -std::numeric_limits<double>::infinity()}) {
    double s = 0.0, c = 0.0;
    sinCos(x, &s, &c);
    EXPECT_TRUE(std::isnan(s) && std::isnan(c)) << x;
  }
}

TEST(OptimalControlProblem, BatchedYawTrigOfSeveralDronesEqualsEachModelAlone) {
  // Given three drones (one with saturated inputs) and an obstacle block between them: the
  // problem computes the drones' yaw trigonometry for the stage at once
  OptimalControlProblem problem;
  const auto drone = std::make_shared<VelocityDroneModel>();
  const auto saturated = std::make_shared<SaturatedInputModel>(drone, -Vec4::Ones(), Vec4::Ones());
  problem.addBlock(drone);
  problem.addBlock(std::make_shared<ConstantVelocityPoint>());
  problem.addBlock(saturated);
  problem.addBlock(drone);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> uni(-4.0, 4.0);
  Vec x(problem.nx()), u(problem.nu());
  for (Eigen::Index i = 0; i < x.size(); ++i) x[i] = uni(rng);
  for (Eigen::Index i = 0; i < u.size(); ++i) u[i] = 0.3 * uni(rng);
  std::vector<double> cache(problem.dataSize(), kNaN);
  Vec dx(problem.nx());
  // When the stacked dynamics run with a cache
  problem.dynamics(x, u, dx, cache.data());
  // Then each block's rate is its model's own (to the vector trig's few ulp), and each drone's
  // cache holds cos and sin of its yaw
  for (const auto& b : problem.blocks()) {
    SCOPED_TRACE(b.model->name());
    const int nx = b.model->nx(), nu = b.model->nu();
    Vec alone(nx);
    b.model->f(x.segment(b.x_offset, nx), u.segment(b.u_offset, nu), alone);
    for (int k = 0; k < nx; ++k) EXPECT_NEAR(dx[b.x_offset + k], alone[k], 1e-14);
    if (b.model->yawTrigInCache()) {
      const double yaw = x[b.x_offset + b.model->yawIndex()];
      EXPECT_NEAR(cache[b.data_offset], std::cos(yaw), 1e-15);
      EXPECT_NEAR(cache[b.data_offset + 1], std::sin(yaw), 1e-15);
    }
  }
}

}  // namespace
}  // namespace fleetmpc
