// The CMSCGMRES solver against an independent reference solve, and its edge cases.
#include <gtest/gtest.h>

#include <Eigen/LU>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>

#include "fleetmpc/core/cmscgmres.hpp"
#include "fleetmpc/core/solver_test_access.hpp"
#include "fleetmpc/core/velocity_drone_model.hpp"
#include "reference_newton.hpp"

namespace fleetmpc {
namespace {

using testing::ReferenceLayout;

struct SingleDrone {
  OptimalControlProblem problem;
  std::shared_ptr<QuadraticTrackingCost> tracking;
  explicit SingleDrone(bool with_obstacle = false) {
    problem.addBlock(std::make_shared<VelocityDroneModel>());
    if (with_obstacle) problem.addBlock(std::make_shared<ConstantVelocityPoint>());
    Vec6 q;
    q << 1, 1, 1, 1, 0, 0;
    tracking = std::make_shared<QuadraticTrackingCost>(0, 0, q, Vec4::Ones(), q, 3);
    Vec6 target;
    target << 0.5, 0.3, 1.0, 0.4, 0, 0;
    tracking->setTarget(target);
    problem.addCost(tracking);
    problem.addCost(std::make_shared<InputBoundCost>(0, -Vec4::Ones(), Vec4::Ones()));
    if (with_obstacle) {
      problem.addCost(SigmoidAvoidanceCost::betweenStates(0, 6, SigmoidParams{}));
    }
  }
};

Vec testState(bool with_obstacle) {
  Vec x0(with_obstacle ? 12 : 6);
  x0.head<6>() << 0.1, -0.2, 1.1, 0.2, 0.1, -0.1;
  if (with_obstacle) x0.tail<6>() << 0.4, 0.0, 1.0, 0.05, 0.0, 0.0;
  return x0;
}

// Packs the solver's (U, X, Lambda) into the reference layout.
Vec packSolver(const CmscgmresSolver& s) {
  const int nx = s.nx(), nu = s.nu(), n = s.stages();
  Vec z(n * nu + 2 * n * nx);
  z << s.inputs(), s.states().tail(n * nx), s.costates().tail(n * nx);
  return z;
}

class SolverVsReference : public ::testing::TestWithParam<bool> {};

TEST_P(SolverVsReference, ContinuationConvergesToTheNewtonSolution) {
  // Given a fixed state and target, and the reference solution (Newton on F = 0 to 1e-10)
  const bool with_obstacle = GetParam();
  SingleDrone d(with_obstacle);
  SolverSettings s;
  CmscgmresSolver solver(&d.problem, s);
  const Vec x0 = testState(with_obstacle);
  const ReferenceLayout layout{d.problem.nx(), d.problem.nu(), s.stages, solver.dtau()};
  Vec z = Vec::Zero(layout.size());
  const double ref_residual = testing::referenceNewton(d.problem, layout, 0.0, x0, z, 1e-10);
  ASSERT_LE(ref_residual, 1e-10);

  // When the solver starts from a perturbed solution and runs continuation updates with x0 fixed
  ASSERT_EQ(solver.initialize(0.0, x0).status, SolveStatus::kOk);
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, 0.05);
  for (Eigen::Index i = 0; i < SolverTestAccess::inputs(solver).size(); ++i)
    SolverTestAccess::inputs(solver)[i] += noise(rng);
  for (Eigen::Index i = d.problem.nx(); i < SolverTestAccess::states(solver).size(); ++i) {
    SolverTestAccess::states(solver)[i] += noise(rng);
  }
  const Vec zero = Vec::Zero(d.problem.nx());
  SolveInfo info;
  for (int k = 0; k < 40; ++k) info = solver.update(0.0, x0, zero);

  // Then it agrees with the reference within 1e-6 and its residual is (near) zero
  EXPECT_EQ(info.status, SolveStatus::kOk);
  const Vec diff = packSolver(solver) - z;
  EXPECT_LE(diff.cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_LE(info.residual, 1e-7);
}

INSTANTIATE_TEST_SUITE_P(SingleDroneWithAndWithoutObstacle, SolverVsReference,
                         ::testing::Values(false, true));

TEST(Solver, GmresToleranceStopsEarlyWithNearlyTheSameStep) {
  // Given the perturbed start of the reference test, solved twice from the same point: GMRES to
  // kmax (tolerance 0, as in the paper) and stopped at ||b - A w|| <= 1e-4 ||b|| (the default)
  SingleDrone d;
  const Vec x0 = testState(false);
  const Vec zero = Vec::Zero(6);
  auto run = [&](double tolerance, int updates, Vec* u_after, int* iterations) {
    SolverSettings s;
    s.gmres_tolerance = tolerance;
    CmscgmresSolver solver(&d.problem, s);
    EXPECT_EQ(solver.initialize(0.0, x0).status, SolveStatus::kOk);
    std::mt19937 rng(7);
    std::normal_distribution<double> noise(0.0, 0.05);
    for (Eigen::Index i = 0; i < SolverTestAccess::inputs(solver).size(); ++i)
      SolverTestAccess::inputs(solver)[i] += noise(rng);
    *iterations = 0;
    for (int k = 0; k < updates; ++k) {
      const SolveInfo info = solver.update(0.0, x0, zero);
      EXPECT_EQ(info.status, SolveStatus::kOk);
      *iterations += info.gmres_iterations;
    }
    *u_after = solver.inputs();
  };
  Vec u_exact, u_inexact, u_start;
  int it_exact = 0, it_inexact = 0, unused = 0;
  run(0.0, 0, &u_start, &unused);
  // When one update runs, and then 20
  run(0.0, 1, &u_exact, &it_exact);
  run(1e-4, 1, &u_inexact, &it_inexact);
  // Then the first step is the same to 1e-3 of its length, and after 20 updates both are solved,
  // the inexact one with fewer GMRES iterations
  EXPECT_LE((u_inexact - u_exact).norm(), 1e-3 * (u_exact - u_start).norm());
  run(0.0, 20, &u_exact, &it_exact);
  run(1e-4, 20, &u_inexact, &it_inexact);
  EXPECT_LE((u_inexact - u_exact).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_EQ(it_exact, 20 * SolverSettings{}.kmax);
  EXPECT_LT(it_inexact, it_exact * 3 / 4);  // measured: 127 of 200
}

TEST(Solver, InitializeReachesTheReferenceOptimumFromAFarTargetBehindAnObstacle) {
  // Given safe_avoidance's first OCP: the drone 4 m from its target, the obstacle (b = 30, a = 3,
  // d = 1, carried as states) between them, inputs saturating over the horizon. Newton with a
  // line search on ||H_u|| alone stalls on it (||H_u|| 0.35).
  OptimalControlProblem problem;
  problem.addBlock(std::make_shared<VelocityDroneModel>());
  problem.addBlock(std::make_shared<ConstantVelocityPoint>());
  Vec6 q, target;
  q << 1, 1, 3, 1, 0, 0;
  target << 0.2, 2.0, 1.0, 0.0, 0.0, 0.0;
  auto tracking = std::make_shared<QuadraticTrackingCost>(0, 0, q, Vec4::Ones(), q, 3);
  tracking->setTarget(target);
  problem.addCost(tracking);
  problem.addCost(std::make_shared<InputBoundCost>(0, -Vec4::Ones(), Vec4::Ones()));
  SigmoidParams sigmoid;
  sigmoid.a = 3.0;
  sigmoid.b = 30.0;
  sigmoid.d = 1.0;
  problem.addCost(SigmoidAvoidanceCost::betweenStates(0, 6, sigmoid));
  Vec x0 = Vec::Zero(12);
  x0.head<3>() << 0.0, -2.0, 1.0;
  x0.segment<3>(6) << 0.0, 0.0, 1.0;
  SolverSettings s;
  CmscgmresSolver solver(&problem, s);
  // When it initialises from zero inputs
  const SolveInfo info = solver.initialize(0.0, x0);
  // Then it reaches the optimality conditions, and the reference Newton solve (dense Jacobian of
  // the multiple-shooting F, Eigen LU) started there confirms them: it stays within 1e-8
  ASSERT_EQ(info.status, SolveStatus::kOk);
  EXPECT_LE(info.residual, 1e-9);
  EXPECT_GT(solver.inputs().cwiseAbs().maxCoeff(), 1.0);  // saturated: the hard case
  const ReferenceLayout layout{problem.nx(), problem.nu(), s.stages, solver.dtau()};
  Vec z = packSolver(solver);
  const Vec start = z;
  EXPECT_LE(testing::referenceNewton(problem, layout, 0.0, x0, z, 1e-10), 1e-10);
  EXPECT_LE((z - start).cwiseAbs().maxCoeff(), 1e-8);
}

TEST(Solver, InitializeSolvesTheOcpFromZeros) {
  SingleDrone d;
  CmscgmresSolver solver(&d.problem, SolverSettings{});
  const Vec x0 = testState(false);
  const SolveInfo info = solver.initialize(0.0, x0);
  EXPECT_EQ(info.status, SolveStatus::kOk);
  // Newton converged: the full residual (with exact single-shooting states) is at the tolerance.
  EXPECT_LE(SolverTestAccess::residualNorm(solver, 0.0, x0), 1e-8);
  const ReferenceLayout layout{6, 4, 10, solver.dtau()};
  Vec z = packSolver(solver);
  EXPECT_LE(testing::referenceResidual(d.problem, layout, 0.0, x0, z).norm(), 1e-8);
}

TEST(Solver, CondensedProductEqualsTheReducedDenseJacobian) {
  // Given a non-optimal multiple-shooting point (states and costates with defects)
  SingleDrone d(true);
  SolverSettings s;
  s.fd_step = 1e-7;  // forward-difference error O(h) below the comparison tolerance
  CmscgmresSolver solver(&d.problem, s);
  const Vec x0 = testState(true);
  ASSERT_EQ(solver.initialize(0.0, x0).status, SolveStatus::kOk);
  std::mt19937 rng(11);
  std::normal_distribution<double> noise(0.0, 0.1);
  for (Eigen::Index i = 0; i < SolverTestAccess::inputs(solver).size(); ++i)
    SolverTestAccess::inputs(solver)[i] += noise(rng);
  for (Eigen::Index i = 12; i < SolverTestAccess::states(solver).size(); ++i)
    SolverTestAccess::states(solver)[i] += noise(rng);
  for (Eigen::Index i = 12; i < SolverTestAccess::costates(solver).size(); ++i)
    SolverTestAccess::costates(solver)[i] += noise(rng);

  // When the dense Jacobian's Schur complement onto U is formed (states, costates eliminated)
  const int nx = 12, nu = 4, n = 10;
  const ReferenceLayout layout{nx, nu, n, solver.dtau()};
  const Vec z = packSolver(solver);
  const Mat J = testing::referenceJacobian(d.problem, layout, 0.0, x0, z);
  const int nU = n * nu, nZ = 2 * n * nx;
  // Rows: [Fx, Flambda] (nZ) then Fu (nU); columns: U (nU) then (X, Lambda) (nZ).
  const Mat Jzu = J.block(0, 0, nZ, nU), Jzz = J.block(0, nU, nZ, nZ);
  const Mat Juu = J.block(nZ, 0, nU, nU), Juz = J.block(nZ, nU, nU, nZ);
  const Mat S = Juu - Juz * Jzz.partialPivLu().solve(Jzu);

  // Then the condensed operator A(W) of the solver equals S W for random W
  Vec w(nU), out(nU);
  std::uniform_real_distribution<double> uni(-1, 1);
  for (int trial = 0; trial < 3; ++trial) {
    for (int i = 0; i < nU; ++i) w[i] = uni(rng);
    SolverTestAccess::condensedProduct(solver, 0.0, x0, Vec::Zero(nx), w, out);
    const Vec expected = S * w;
    EXPECT_LE((out - expected).norm(), 1e-4 * expected.norm()) << "trial " << trial;
  }
}

TEST(Solver, StartingExactlyAtTheOptimumGivesNoNaN) {
  // Given a drone hovering exactly at its target: F = 0 exactly, U = 0
  SingleDrone d;
  Vec6 target;
  target << 0.5, 0.3, 1.0, 0.4, 0, 0;
  CmscgmresSolver solver(&d.problem, SolverSettings{});
  const Vec x0 = target;
  ASSERT_EQ(solver.initialize(0.0, x0).status, SolveStatus::kOk);
  // When updates run at the optimum (zero GMRES right-hand side)
  SolveInfo info;
  for (int k = 0; k < 5; ++k) info = solver.update(0.1 * k, x0);
  // Then nothing turns into NaN and the residual stays zero
  EXPECT_EQ(info.status, SolveStatus::kOk);
  EXPECT_TRUE(solver.inputs().allFinite());
  EXPECT_LE(info.residual, 1e-12);
  EXPECT_LE(solver.firstInput().cwiseAbs().maxCoeff(), 1e-12);
}

TEST(Solver, ReportsNonFiniteStateAndKeepsTheSolution) {
  SingleDrone d;
  CmscgmresSolver solver(&d.problem, SolverSettings{});
  Vec x0 = testState(false);
  ASSERT_EQ(solver.initialize(0.0, x0).status, SolveStatus::kOk);
  const Vec before = solver.inputs();
  x0[0] = std::nan("");
  const SolveInfo info = solver.update(0.1, x0);
  EXPECT_EQ(info.status, SolveStatus::kNonFinite);
  EXPECT_TRUE(solver.inputs().isApprox(before));
}

TEST(Solver, RefusesACostTermThatReachesOutsideTheStage) {
  // The kernels take raw pointers: a term whose offsets do not fit the problem must be refused
  // when the solver is built, naming the term and the range, not read out of bounds later.
  SingleDrone d;  // nx = 6, nu = 4
  d.problem.addCost(SigmoidAvoidanceCost::betweenStates(0, 6, SigmoidParams{}));
  try {
    CmscgmresSolver solver(&d.problem, SolverSettings{});
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "SigmoidAvoidanceCost uses x[6, 9) but the problem's x has 6 entries");
  }
  SingleDrone ok(true);  // the same term with the obstacle's states present
  EXPECT_NO_THROW(CmscgmresSolver(&ok.problem, SolverSettings{}));
}

// A state-only term that asks to be evaluated over the stages at once, through the default
// addStateGradientOverStages (stage by stage): the solver's batched path with known results.
class StageBatched final : public CostTerm {
 public:
  StageBatched(CostTermPtr inner, bool state_only) : inner_(std::move(inner)), so_(state_only) {}
  std::string name() const override { return "StageBatched"; }
  double value(double t, ConstVecRef x, ConstVecRef u) const override {
    return inner_->value(t, x, u);
  }
  void addGradientKernel(double t, const double* x, const double* u, double* gx,
                         double* gu) const override {
    inner_->addGradientKernel(t, x, u, gx, gu);
  }
  void checkSizes(int nx, int nu) const override { inner_->checkSizes(nx, nu); }
  bool stateOnly() const override { return so_; }
  bool batchesStages() const override { return true; }

 private:
  CostTermPtr inner_;
  bool so_;
};

TEST(Solver, StageBatchedTermsGiveTheSameUpdatesAsPerStageTerms) {
  // Given the drone and a moving obstacle, once with the avoidance term evaluated per stage and
  // once as a term the solver evaluates over the stages between its forward and backward passes
  SingleDrone per_stage(true);
  SingleDrone batched(false);
  batched.problem.addBlock(std::make_shared<ConstantVelocityPoint>());
  batched.problem.addCost(std::make_shared<StageBatched>(
      SigmoidAvoidanceCost::betweenStates(0, 6, SigmoidParams{}), true));
  ASSERT_TRUE(batched.problem.hasStageBatchedTerms());
  SolverSettings s;
  CmscgmresSolver a(&per_stage.problem, s), b(&batched.problem, s);
  const Vec x0 = testState(true);
  a.initialize(0.0, x0);
  b.initialize(0.0, x0);
  // Then 20 updates agree to the last bit (the same additions in the same order)
  for (int k = 1; k <= 20; ++k) {
    const SolveInfo ia = a.update(0.01 * k, x0), ib = b.update(0.01 * k, x0);
    ASSERT_EQ(ia.status, SolveStatus::kOk);
    EXPECT_EQ(ia.residual, ib.residual) << "update " << k;
    EXPECT_EQ(ia.gmres_iterations, ib.gmres_iterations);
  }
  EXPECT_EQ(a.inputs(), b.inputs());
  EXPECT_EQ(a.costates(), b.costates());
  // And a term that batches stages must be state-only (the solver gives it no inputs)
  OptimalControlProblem p;
  p.addBlock(std::make_shared<VelocityDroneModel>());
  EXPECT_THROW(p.addCost(std::make_shared<StageBatched>(per_stage.tracking, false)),
               std::invalid_argument);
}

TEST(Solver, UpdateBeforeInitializeIsReported) {
  SingleDrone d;
  CmscgmresSolver solver(&d.problem, SolverSettings{});
  EXPECT_EQ(solver.update(0.0, testState(false)).status, SolveStatus::kNotInitialized);
}

// The message of the std::invalid_argument that f throws ("" if it throws none).
template <class F>
std::string invalidArgument(F&& f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

TEST(SolverInterface, WrongSizedArgumentsAreNamedErrorsAndLeaveTheSolutionAlone) {
  // Given an initialised solver of one drone and an obstacle (nx 12, nu 4, N 10)
  SingleDrone d(true);
  CmscgmresSolver solver(&d.problem, SolverSettings{});
  const Vec x0 = testState(true);
  ASSERT_EQ(solver.initialize(0.0, x0).status, SolveStatus::kOk);
  ASSERT_EQ(solver.update(0.1, x0).status, SolveStatus::kOk);
  const Vec u = solver.inputs(), x = solver.states();
  // When x0, x0dot or the initial guess have the wrong size (short and long)
  // Then each is a std::invalid_argument naming the call, the argument, the expected and the
  // given size, and the solution is unchanged (no write past a buffer: the ASan build runs this)
  EXPECT_EQ(invalidArgument([&] { solver.update(0.2, Vec::Zero(6)); }),
            "CmscgmresSolver::update: x0 must have 12 entries (the problem's nx), got 6");
  EXPECT_EQ(invalidArgument([&] { solver.update(0.2, x0, Vec::Zero(6)); }),
            "CmscgmresSolver::update: x0dot must have 12 entries (the problem's nx), got 6");
  EXPECT_EQ(invalidArgument([&] { solver.update(0.2, x0, Vec::Zero(100)); }),
            "CmscgmresSolver::update: x0dot must have 12 entries (the problem's nx), got 100");
  EXPECT_EQ(invalidArgument([&] { solver.update(0.2, Vec::Zero(13), Vec::Zero(12)); }),
            "CmscgmresSolver::update: x0 must have 12 entries (the problem's nx), got 13");
  EXPECT_EQ(invalidArgument([&] { solver.initialize(0.2, Vec::Zero(0)); }),
            "CmscgmresSolver::initialize: x0 must have 12 entries (the problem's nx), got 0");
  EXPECT_EQ(invalidArgument([&] { solver.setInitialGuess(Vec::Zero(4)); }),
            "CmscgmresSolver::setInitialGuess: inputs must have 40 entries (stages * nu), got 4");
  EXPECT_EQ(invalidArgument([&] { solver.setInitialGuess(Vec::Zero(400)); }),
            "CmscgmresSolver::setInitialGuess: inputs must have 40 entries (stages * nu), got 400");
  EXPECT_EQ(solver.inputs(), u);
  EXPECT_EQ(solver.states(), x);
  EXPECT_TRUE(solver.initialized());
  EXPECT_EQ(solver.status(), SolveStatus::kOk);
}

TEST(SolverInterface, AProblemThatGrewAfterSetupIsRefused) {
  // Given a solver set up for one drone, whose problem then gets a second block
  SingleDrone d;
  CmscgmresSolver solver(&d.problem, SolverSettings{});
  ASSERT_EQ(solver.initialize(0.0, testState(false)).status, SolveStatus::kOk);
  d.problem.addBlock(std::make_shared<ConstantVelocityPoint>());
  // When it is updated, Then it refuses with a logic_error saying what changed (its workspace
  // is sized for nx 6: running would read and write past it)
  try {
    solver.update(0.1, testState(true));
    FAIL() << "no error";
  } catch (const std::logic_error& e) {
    EXPECT_STREQ(e.what(),
                 "CmscgmresSolver::update: the problem changed size after setup (nx 6 -> 12, nu 4 "
                 "-> 4); build a new solver");
  }
}

TEST(SolverInterface, InitialGuessIsWhereInitializeStartsAndStatusReportsTheLastCall) {
  // Given two solvers of one problem and a target far away
  SingleDrone d;
  SolverSettings s;
  s.init_max_iterations = 1;  // one Newton step: where it ends depends on where it starts
  CmscgmresSolver a(&d.problem, s), b(&d.problem, s);
  const Vec x0 = testState(false);
  EXPECT_EQ(a.status(), SolveStatus::kNotInitialized);
  ASSERT_EQ(a.initialize(0.0, x0).status, SolveStatus::kOk);
  EXPECT_EQ(a.status(), SolveStatus::kOk);
  // When b starts from a's one-step result as its guess
  b.setInitialGuess(a.inputs());
  EXPECT_FALSE(b.initialized());
  b.initialize(0.0, x0);
  // Then b's single step goes on from there: closer to the optimum than a's step from zeros
  SolverSettings full;
  CmscgmresSolver c(&d.problem, full);
  ASSERT_EQ(c.initialize(0.0, x0).status, SolveStatus::kOk);
  EXPECT_LT((b.inputs() - c.inputs()).norm(), 0.5 * (a.inputs() - c.inputs()).norm());
  // And a guess drops a running continuation: the next update is not applied
  ASSERT_EQ(a.update(0.1, x0).status, SolveStatus::kOk);
  a.setInitialGuess(Vec::Zero(a.inputs().size()));
  EXPECT_EQ(a.update(0.2, x0).status, SolveStatus::kNotInitialized);
  EXPECT_EQ(a.info().status, SolveStatus::kNotInitialized);
}

TEST(ModelData, SolversSharingOneProblemAndItsModelsKeepTheirOwnData) {
  // Given one problem (its models and cost terms) set up twice, and a third copy of its own
  SingleDrone shared(true), alone(true);
  CmscgmresSolver a(&shared.problem, SolverSettings{}), b(&shared.problem, SolverSettings{});
  CmscgmresSolver c(&alone.problem, SolverSettings{});
  EXPECT_EQ(shared.problem.createData(10).size(), 10u * shared.problem.dataSize());
  Vec xa = testState(true), xb = testState(true);
  xb.head<3>() += Vec3(0.4, -0.3, 0.2);
  ASSERT_EQ(a.initialize(0.0, xa).status, SolveStatus::kOk);
  ASSERT_EQ(b.initialize(0.0, xb).status, SolveStatus::kOk);
  ASSERT_EQ(c.initialize(0.0, xa).status, SolveStatus::kOk);
  // When a and b update in turn at different states (each roll-out's forward pass leaves the
  // yaw's trigonometry for its backward pass), and c follows a alone
  for (int k = 1; k <= 10; ++k) {
    xa[3] += 0.05;
    xb[3] -= 0.07;
    ASSERT_EQ(a.update(0.1 * k, xa).status, SolveStatus::kOk);
    ASSERT_EQ(b.update(0.1 * k, xb).status, SolveStatus::kOk);
    ASSERT_EQ(c.update(0.1 * k, xa).status, SolveStatus::kOk);
  }
  // Then a is c to the bit: the per-stage data lives in each solver, not in the shared models
  EXPECT_EQ(a.inputs(), c.inputs());
  EXPECT_EQ(a.states(), c.states());
  EXPECT_NE(a.inputs(), b.inputs());
}

TEST(SolverSettings, ValidationNamesTheFieldAndAcceptsDefaults) {
  EXPECT_NO_THROW(SolverSettings{}.validate());
  SolverSettings s;
  s.stages = 0;
  try {
    s.validate();
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("stages"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("0"), std::string::npos);
  }
  s = SolverSettings{};
  s.horizon = -1.0;
  EXPECT_THROW(s.validate(), std::invalid_argument);
  for (double tol : {-1e-3, 1.0, std::numeric_limits<double>::quiet_NaN()}) {
    s = SolverSettings{};
    s.gmres_tolerance = tol;
    try {
      s.validate();
      FAIL() << tol;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("gmres_tolerance"), std::string::npos) << e.what();
    }
  }
}

TEST(Yaw, ErrorIsWrappedSoTheTurnGoesTheShortWay) {
  // Given a drone at yaw -3.0 rad and a target at yaw +3.0 rad (0.28 rad apart through pi)
  SingleDrone d;
  Vec6 target;
  target << 0, 0, 1, 3.0, 0, 0;
  d.tracking->setTarget(target);
  CmscgmresSolver solver(&d.problem, SolverSettings{});
  Vec x(6);
  x << 0, 0, 1, -3.0, 0, 0;
  ASSERT_EQ(solver.initialize(0.0, x).status, SolveStatus::kOk);
  const VelocityDroneModel model;
  Vec dx(6), u(4);
  double min_abs_psi = 10.0;
  // When the loop runs for 3 s (Euler on the model at 1 ms)
  for (int k = 0; k < 30; ++k) {
    solver.update(0.1 * k, x);
    u = solver.firstInput().cwiseMax(-1.0).cwiseMin(1.0);
    for (int s = 0; s < 100; ++s) {
      model.f(x, u, dx);
      x += 1e-3 * dx;
      x[3] = wrapAngle(x[3]);
      min_abs_psi = std::min(min_abs_psi, std::abs(x[3]));
    }
  }
  // Then it turned through pi (never near 0) and reached the target yaw
  EXPECT_GT(min_abs_psi, 2.9);
  EXPECT_LT(std::abs(wrapAngle(x[3] - 3.0)), 0.02);
}

TEST(WrapAngle, MapsToHalfOpenInterval) {
  EXPECT_DOUBLE_EQ(wrapAngle(M_PI), M_PI);
  EXPECT_DOUBLE_EQ(wrapAngle(-M_PI), M_PI);
  EXPECT_NEAR(wrapAngle(3 * M_PI + 0.1), -M_PI + 0.1, 1e-12);
  EXPECT_NEAR(wrapAngle(-0.5), -0.5, 1e-15);
}

}  // namespace
}  // namespace fleetmpc
