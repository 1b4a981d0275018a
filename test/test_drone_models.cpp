// Drone models through the registry: parameters, validation, the observer contract, and every
// registered model's derivatives against central differences.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>

#include "fleetmpc/core/drone_model.hpp"
#include "fleetmpc/core/velocity_drone_model.hpp"
#include "fleetmpc/core/velocity_lag_drone_model.hpp"

namespace fleetmpc {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

template <class F>
std::string invalidArgument(F&& f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

TEST(DroneModelRegistry, BuildsTheVelocityModelWithDefaultsAndGivenParameters) {
  const DroneModelRegistry& r = DroneModelRegistry::instance();
  // Given the velocity type with one parameter given
  const DroneModelPtr m = r.create("velocity", {{"b_f", 2.0}});
  // Then it is the paper's model with that parameter and the others' defaults
  ASSERT_EQ(m->type(), "velocity");
  EXPECT_EQ(m->nx(), 6);
  EXPECT_EQ(m->nu(), 4);
  const ModelParameters p = m->parameters();
  EXPECT_DOUBLE_EQ(p.at("b_f"), 2.0);
  EXPECT_DOUBLE_EQ(p.at("a_f"), -0.5092);
  EXPECT_EQ(p.size(), r.find("velocity")->parameters.size());
  Vec x = Vec::Zero(6), u = Vec::Zero(4), dx(6);
  u[DroneModel::kUf] = 1.0;
  m->f(x, u, dx);
  EXPECT_DOUBLE_EQ(dx[DroneModel::kVx], 2.0);
}

TEST(DroneModelRegistry, RefusesUnknownTypesParametersAndValuesOutOfRangeByName) {
  const DroneModelRegistry& r = DroneModelRegistry::instance();
  EXPECT_EQ(invalidArgument([&] {
              r.create("quad9");
            }).rfind("unknown drone model type 'quad9' (registered: velocity", 0),
            0u);
  EXPECT_EQ(invalidArgument([&] {
              r.create("velocity", {{"b_x", 1.0}});
            }),
            "drone model 'velocity': unknown parameter 'b_x' (parameters: a_z, b_z, a_psi, b_psi, "
            "a_f, b_f, a_s, b_s)");
  EXPECT_EQ(invalidArgument([&] {
              r.create("velocity", {{"b_f", 0.0}});
            }),
            "drone model 'velocity': b_f must be in (0, 50] per unit command, got 0");
  EXPECT_EQ(invalidArgument([&] {
              r.create("velocity", {{"a_f", kNaN}});
            }),
            "drone model 'velocity': a_f must be in [-50, 50] 1/s, got nan");
}

TEST(DroneModelRegistry, AddingAModelIsOneEntryAndItsShapeIsChecked) {
  DroneModelRegistry r;  // a registry of its own: the process-wide one keeps its built-ins
  DroneModelRegistry::Entry e{"slow",
                              "the velocity model at half gain",
                              {{"k", 0.5, 0.0, 1.0, true, "", "gain factor"}},
                              [](const ModelParameters& p) -> DroneModelPtr {
                                VelocityDroneParams v;
                                v.b_f *= p.at("k");
                                return std::make_shared<VelocityDroneModel>(v);
                              }};
  r.add(e);
  EXPECT_EQ(r.types(), std::vector<std::string>{"slow"});
  EXPECT_DOUBLE_EQ(r.create("slow")->parameters().at("b_f"), 0.5 * 1.458);
  EXPECT_EQ(invalidArgument([&] { r.add(e); }),
            "DroneModelRegistry::add: drone model type 'slow' is already registered");
  DroneModelRegistry::Entry bad = e;
  bad.type = "bad_default";
  bad.parameters[0].default_value = 2.0;
  EXPECT_EQ(invalidArgument([&] { r.add(bad); }),
            "drone model 'bad_default': k must be in (0, 1] , got 2");
  DroneModelRegistry::Entry none = e;
  none.type = "none";
  none.make = [](const ModelParameters&) -> DroneModelPtr { return nullptr; };
  r.add(none);
  EXPECT_EQ(invalidArgument([&] { r.create("none"); }),
            "drone model 'none': its factory built nothing (a drone model has 6 to 16 states)");
}

TEST(VelocityDroneModel, HoverInputHoldsAltitudeAndYawAndDampsTheBodyVelocities) {
  const VelocityDroneModel m;
  Vec x(6);
  x << 0.3, -0.2, 1.5, 0.7, 0.4, -0.3;
  const Vec4 u = m.hoverInput(x, 0.5);
  Vec dx(6);
  m.f(x, Vec(u), dx);
  EXPECT_NEAR(dx[DroneModel::kZ], 0.0, 1e-15);
  EXPECT_NEAR(dx[DroneModel::kPsi], 0.0, 1e-15);
  EXPECT_NEAR(dx[DroneModel::kVx], -x[DroneModel::kVx] / 0.5, 1e-12);
  EXPECT_NEAR(dx[DroneModel::kVy], -x[DroneModel::kVy] / 0.5, 1e-12);
}

TEST(VelocityDroneModel, ItsInlinedEulerStepsAreTheGenericOnes) {
  // The braking check's integration: the override (kernel and hover inlined, the yaw's trig
  // kept while the yaw holds) against DroneModel's default (fKernel and hoverInput per step)
  const VelocityDroneModel m;
  double a[6] = {0.3, -0.2, 1.5, 0.7, 1.2, -0.4}, b[6];
  std::copy(a, a + 6, b);
  const Vec4 u(0.8, -0.5, 0.3, 0.6);
  std::vector<double> data = m.createData();
  m.fKernel(a, u.data(), b, data.data());  // a's data (b as scratch)
  std::copy(a, a + 6, b);
  // In two calls along one path, the data carried from the first to the second
  m.eulerSteps(a, data.data(), u, 30, 0.5, 150, 0.005);
  m.eulerSteps(a, data.data(), u, 0, 0.5, 250, 0.005);
  m.DroneModel::eulerSteps(b, nullptr, u, 30, 0.5, 400, 0.005);
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(a[i], b[i], 1e-12) << "state " << i;
  EXPECT_NEAR(data[0], std::cos(a[3]), 1e-15);
  EXPECT_NEAR(data[1], std::sin(a[3]), 1e-15);
  EXPECT_LT(std::hypot(a[4], a[5]), 0.05);  // 2 s of hover: the body velocities decayed
}

TEST(DroneModel, TheVelocityModelsObserverIsTheMeasurement) {
  const DroneModelPtr m = DroneModelRegistry::instance().create("velocity");
  Vec6 meas;
  meas << 1, 2, 3, 0.4, 0.5, 0.6;
  Vec x = Vec::Constant(6, kNaN);
  m->initialEstimate(meas, x);
  EXPECT_EQ(Vec6(x), meas);
  meas[2] = 3.5;
  m->estimate(meas, x, Vec4(1, 0, 1, 0), 0.1, x);
  EXPECT_EQ(Vec6(x), meas);
}

// Central differences of a model's f with respect to x (wrt_x) or u.
Mat numericJacobian(const DynamicsModel& model, const Vec& x, const Vec& u, bool wrt_x) {
  constexpr double h = 1e-6;
  const Vec& z = wrt_x ? x : u;
  Mat J(model.nx(), z.size());
  Vec fp(model.nx()), fm(model.nx());
  for (Eigen::Index j = 0; j < z.size(); ++j) {
    Vec zp = z, zm = z;
    zp[j] += h;
    zm[j] -= h;
    model.f(wrt_x ? zp : x, wrt_x ? u : zp, fp);
    model.f(wrt_x ? zm : x, wrt_x ? u : zm, fm);
    J.col(j) = (fp - fm) / (2 * h);
  }
  return J;
}

void expectClose(const Mat& analytic, const Mat& numeric, const std::string& what) {
  ASSERT_EQ(analytic.rows(), numeric.rows()) << what;
  ASSERT_EQ(analytic.cols(), numeric.cols()) << what;
  for (Eigen::Index i = 0; i < analytic.size(); ++i) {
    const double scale = std::max(1e-1, std::abs(numeric.data()[i]));
    EXPECT_NEAR(analytic.data()[i], numeric.data()[i], 1e-6 * scale) << what << " entry " << i;
  }
}

/// The reusable check of a model's hand-written derivatives: at random (x, u, lambda), the dense
/// Jacobians against central differences of f, the vector-Jacobian products against them (every
/// entry written: they start as NaN), and the kernels with the model's per-stage data (what the
/// solver calls) equal to the plain f and vjp.
void expectDerivativesMatchCentralDifferences(const DynamicsModel& m, unsigned seed) {
  SCOPED_TRACE(m.name());
  const int nx = m.nx(), nu = m.nu();
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uni(-2.0, 2.0);
  for (int trial = 0; trial < 20; ++trial) {
    Vec x(nx), u(nu), lambda(nx);
    for (Vec* v : {&x, &u, &lambda}) {
      for (Eigen::Index i = 0; i < v->size(); ++i) (*v)[i] = uni(rng);
    }
    Mat fx(nx, nx), fu(nx, nu);
    m.jacobians(x, u, fx, fu);
    expectClose(fx, numericJacobian(m, x, u, true), "f_x");
    expectClose(fu, numericJacobian(m, x, u, false), "f_u");
    Vec hx = Vec::Constant(nx, kNaN), hu = Vec::Constant(nu, kNaN);
    m.vjp(x, u, lambda, hx, hu);
    expectClose(hx, fx.transpose() * lambda, "f_x' lambda");
    expectClose(hu, fu.transpose() * lambda, "f_u' lambda");
    std::vector<double> data(m.dataSize(), kNaN);
    Vec dx(nx), dx_data(nx), hx_data = Vec::Constant(nx, kNaN), hu_data = Vec::Constant(nu, kNaN);
    m.f(x, u, dx);
    m.fKernel(x.data(), u.data(), dx_data.data(), data.empty() ? nullptr : data.data());
    m.vjpKernel(x.data(), u.data(), lambda.data(), hx_data.data(), hu_data.data(),
                data.empty() ? nullptr : data.data());
    EXPECT_EQ(dx, dx_data);
    EXPECT_EQ(hx, hx_data);
    EXPECT_EQ(hu, hu_data);
  }
}

TEST(DroneModelRegistry, EveryRegisteredModelsDerivativesMatchCentralDifferences) {
  // Every type, at its defaults and with every parameter moved inside its range (a_z, a_psi
  // nonzero: each coefficient exercised).
  const DroneModelRegistry& r = DroneModelRegistry::instance();
  for (const std::string& type : r.types()) {
    ModelParameters moved;
    for (const ModelParameter& p : r.find(type)->parameters) {
      const double v = p.default_value != 0.0 ? 0.8 * p.default_value : -0.3;
      const bool inside = (p.min_open ? v > p.min : v >= p.min) && v <= p.max;
      moved[p.name] = inside ? v : p.default_value;
    }
    expectDerivativesMatchCentralDifferences(*r.create(type), 11);
    expectDerivativesMatchCentralDifferences(*r.create(type, moved), 12);
  }
}

TEST(VelocityLagDroneModel, IsRegisteredWithTheVelocityParametersAndItsLag) {
  const DroneModelPtr m =
      DroneModelRegistry::instance().create("velocity_lag", {{"tau_z", 0.5}, {"b_z", 0.8}});
  ASSERT_EQ(m->type(), "velocity_lag");
  EXPECT_EQ(m->nx(), 7);
  const ModelParameters p = m->parameters();
  EXPECT_DOUBLE_EQ(p.at("tau_z"), 0.5);
  EXPECT_DOUBLE_EQ(p.at("b_z"), 0.8);
  EXPECT_DOUBLE_EQ(p.at("observer_gain"), 0.3);
  EXPECT_DOUBLE_EQ(p.at("b_f"), 1.458);
  EXPECT_EQ(invalidArgument([] {
              DroneModelRegistry::instance().create("velocity_lag", {{"tau_z", 0.0}});
            }),
            "drone model 'velocity_lag': tau_z must be in (0, 10] s, got 0");
  // z' is the lagged rate, which moves toward b_z u_z at 1 / tau_z
  Vec x = Vec::Zero(7), u = Vec::Zero(4), dx(7);
  x[VelocityLagDroneModel::kVz] = 0.2;
  u[DroneModel::kUz] = 1.0;
  m->f(x, u, dx);
  EXPECT_DOUBLE_EQ(dx[DroneModel::kZ], 0.2);
  EXPECT_DOUBLE_EQ(dx[VelocityLagDroneModel::kVz], (0.8 - 0.2) / 0.5);
}

TEST(VelocityLagDroneModel, DerivativesMatchCentralDifferences) {
  // Every coefficient exercised: a_z and a_psi nonzero, a lag far from 1 s.
  VelocityDroneParams p;
  p.a_z = -0.3;
  p.a_psi = -0.1;
  p.b_z = 0.7;
  expectDerivativesMatchCentralDifferences(VelocityLagDroneModel(p, 0.37, 0.3), 5);
}

// The true 7-state lag model integrated by RK4 at 1 ms over one period with the command held.
Vec flyLag(const VelocityLagDroneModel& m, Vec x, const Vec4& u, double dt) {
  const int steps = static_cast<int>(std::lround(dt / 1e-3));
  const double h = dt / steps;
  Vec k1(7), k2(7), k3(7), k4(7);
  const Vec uu = u;
  for (int i = 0; i < steps; ++i) {
    m.f(x, uu, k1);
    m.f(x + 0.5 * h * k1, uu, k2);
    m.f(x + 0.5 * h * k2, uu, k3);
    m.f(x + h * k3, uu, k4);
    x += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
  }
  return x;
}

TEST(VelocityLagDroneModel, ObserverFindsTheUnmeasuredClimbRate) {
  // Given a drone climbing at 0.4 m/s that the observer first sees at rest (v_z unknown), flying
  // random vertical commands held for 0.1 s each
  for (double gain : {0.0, 0.3, 1.0}) {
    const VelocityLagDroneModel m(VelocityDroneParams{}, 0.5, gain);
    Vec truth = Vec::Zero(7);
    truth[DroneModel::kZ] = 1.0;
    truth[VelocityLagDroneModel::kVz] = 0.4;
    Vec est(7);
    m.initialEstimate(Vec6(truth.head<6>()), est);
    EXPECT_EQ(est[VelocityLagDroneModel::kVz], 0.0);
    std::mt19937 rng(4);
    std::uniform_real_distribution<double> uni(-1.0, 1.0);
    std::vector<double> errors;
    for (int k = 0; k < 20; ++k) {
      const Vec4 u(uni(rng), uni(rng), uni(rng), uni(rng));
      truth = flyLag(m, truth, u, 0.1);
      m.estimate(Vec6(truth.head<6>()), est, u, 0.1, est);
      errors.push_back(
          std::abs(est[VelocityLagDroneModel::kVz] - truth[VelocityLagDroneModel::kVz]));
      EXPECT_EQ(Vec6(est.head<6>()), Vec6(truth.head<6>()));
    }
    // Then the error shrinks by (1 - gain) e^(-dt / tau) per update: deadbeat at gain 1, the
    // lag's own decay at 0 (0.4 e^(-0.2) after one update), below 1e-6 m/s after 20 at 0.3
    const double e = std::exp(-0.1 / 0.5);
    EXPECT_NEAR(errors[0], (1.0 - gain) * e * 0.4, 1e-6) << "gain " << gain;
    if (gain == 1.0) {
      EXPECT_LT(errors.back(), 1e-9);
    } else if (gain == 0.3) {
      EXPECT_LT(errors.back(), 1e-5);
    }
  }
}

}  // namespace
}  // namespace fleetmpc
