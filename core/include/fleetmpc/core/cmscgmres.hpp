#pragma once
#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "fleetmpc/core/ocp.hpp"

namespace fleetmpc {

/// What an update does after the continuation step (docs/design.md, "Converged mode").
enum class SolverMode {
  kContinuation,  ///< one linearised step per update, as in the paper (and the correctors)
  /// Then Newton iterations on the OCP at the predicted point until ||F|| <= tolerance or the
  /// time budget would be exceeded by one more roll-out (then SolveStatus::kInaccurate).
  kConverged,
};
const char* toString(SolverMode m);

/// Settings of the condensed multiple-shooting C/GMRES solver (docs/design.md). Paper values
/// as defaults (section III-A). validate() throws std::invalid_argument naming the field and the
/// value when the struct is inconsistent; the ranges in the comments are those the scenario loader
/// enforces (docs/config.md has the reasons).
struct SolverSettings {
  double horizon = 1.0;   ///< T [s], (0, 10]
  int stages = 10;        ///< N, [1, 200]
  double fd_step = 1e-3;  ///< h, forward-difference interval [s], [1e-9, 1e-1]
  int kmax = 10;          ///< GMRES iterations per update (at most), [1, 100]
  /// GMRES stops before kmax once ||b - A dU/dt|| <= gmres_tolerance ||b|| (an inexact Newton
  /// step with forcing term gmres_tolerance; also in the correctors). 0: always kmax iterations,
  /// as in the paper. In [0, 1). The README has what 1e-4 changes.
  double gmres_tolerance = 1e-4;
  double zeta = 10.0;            ///< continuation gain [1/s], (0, 1e3]; zeta * fd_step < 1
  double sampling_period = 0.1;  ///< dt between updates [s] (U += dU/dt * dt), [0.001, 1]
  /// Initialisation (Newton on the single-shooting OCP at t0): iterations, tolerance and GMRES
  /// size.
  int init_max_iterations = 50;  ///< [1, 1000]
  double init_tolerance = 1e-9;  ///< on ||H_u||, [1e-15, 1]
  int init_kmax = 60;            ///< GMRES iterations per Newton step, [1, 500]
  /// A residual ||F|| above this is reported as diverged; [1e-6, 1e12].
  double divergence_residual = 1e6;
  /// Newton corrector steps after the continuation step when its residual exceeds the threshold
  /// (0: pure continuation as in the paper). Each costs about one more update; they run only on
  /// the few updates after a target step or an active-set change of a bound.
  int max_correctors = 0;             ///< [0, 20]
  double corrector_threshold = 1e-2;  ///< [1e-12, 1e6]
  /// GMRES iterations of a corrector step (an inexact Newton step, kept only if it lowers the
  /// residual), [1, 100], at most kmax (the workspace's size). With 4 a corrector costs 8 roll-outs
  /// instead of 14, and paper_square's residual p95 is 4.8e-4 against 3.7e-4 with 10.
  int corrector_kmax = 4;
  /// The continuation's directional products take the stage-batched terms that linearise
  /// (CostTerm::linearizationSize: the map term, the fleet's pair sigmoid) by their first-order
  /// expansion about the roll-out of U rather than anew: O(h^2) apart, where the forward
  /// difference is O(h). Such a term is then evaluated in full 3 times per update instead of
  /// kmax + 5.
  bool linearized_products = true;
  /// Threads of an update, [1, 64]: with more than one, a pool created with the solver splits
  /// each roll-out's forward and costate passes over the dynamics blocks (drones) and the
  /// stage-batched terms (the pair sigmoid, the map term) over stages between them; GMRES stays on
  /// the calling thread. The results equal one thread's bit for bit (docs/design.md, "Threads").
  int threads = 1;
  SolverMode mode = SolverMode::kContinuation;
  /// Converged mode: wall time an update may take, continuation step included [s]; 0 means
  /// 20 % of sampling_period (timeBudget()). [0, 10].
  double time_budget = 0.0;
  /// Converged mode: an update whose ||F|| stays above this is reported kInaccurate. [1e-12, 1].
  double tolerance = 1e-6;
  double timeBudget() const { return time_budget > 0.0 ? time_budget : 0.2 * sampling_period; }
  void validate() const;
};

/// The solver's workspace is refused past this size (CmscgmresSolver's constructor, and the
/// scenario loader before anything is built): a configuration error, not an allocation of
/// gigabytes that ends in an out-of-memory kill.
constexpr double kMaxSolverBytes = 256.0 * 1024.0 * 1024.0;

/// Bytes CmscgmresSolver allocates for a problem of nx stacked states and nu stacked inputs
/// (drones x (states + inputs) plus obstacle states): the 10 state-sized and 9 input-sized vectors
/// per stage, the models' data (data_size doubles per stage) and both GMRES workspaces (an
/// N nu x (k + 1) basis each, k = kmax and init_kmax). Computed in double: no overflow.
double estimatedSolverBytes(int nx, int nu, int data_size, const SolverSettings& s);

enum class SolveStatus {
  kOk,              ///< update applied
  kNonFinite,       ///< NaN/Inf in the residual or the update; the solution was not changed
  kGmresBreakdown,  ///< singular Krylov least-squares system; the solution was not changed
  kDiverged,        ///< residual above divergence_residual; the update was applied
  kNotInitialized,  ///< update() before initialize()
  /// Converged mode: the time budget ran out with ||F|| still above the tolerance; the update
  /// (the best point reached) was applied.
  kInaccurate,
};
const char* toString(SolveStatus s);

/// What one update reports.
struct SolveInfo {
  SolveStatus status = SolveStatus::kNotInitialized;
  /// ||F|| = ||(Fx, Flambda, Fu)|| after the update, at the time and state it was made for:
  /// (t + dt, x0 + dt x0dot). This is what the continuation drives to zero.
  double residual = 0.0;
  /// ||F|| at the start of the update, at the measured (t, x0): includes the jump from a new target
  /// or from the state's deviation from its prediction.
  double residual_before = 0.0;
  double residual_u = 0.0;      ///< ||Fu|| part of residual
  double gmres_residual = 0.0;  ///< ||b - A W|| at the end of GMRES
  int gmres_iterations = 0;
  int correctors = 0;  ///< Newton corrector steps taken in this update
  int iterations = 0;  ///< converged mode: Newton iterations after the continuation step
  double iteration_time_us = 0.0;  ///< converged mode: wall time of those iterations
  double solve_time_us = 0.0;      ///< wall time of the update (steady clock)
};

/// Matrix-free GMRES scratch, sized once (dimension n, at most k iterations).
struct GmresWorkspace {
  void resize(int n, int k);
  Mat basis;       ///< n x (k + 1)
  Mat hessenberg;  ///< (k + 1) x k
  Vec givens_c, givens_s, g, y, r, w;
};

/// Condensed multiple-shooting continuation/GMRES solver (CMSCGMRES), docs/design.md.
/// Unknowns: inputs U (N x nu; the dummy inputs and multipliers of the bounds are eliminated per
/// stage by InputBoundCost), states X and costates Lambda (multiple shooting). GMRES runs on dU/dt
/// only; dX/dt and dLambda/dt follow from the forward and backward recursions.
/// update() allocates nothing: all scratch lives in the workspace sized by the constructor/resize.
///
/// The public interface in the OSQP/acados manner (docs/library.md):
///   setup      CmscgmresSolver(&problem, settings): validates the settings, freezes the sizes
///              (nx, nu, N) and sizes the workspace; the problem must outlive the solver and keep
///              its blocks (update() throws std::logic_error if its sizes changed).
///   warm start setInitialGuess(U), optional, before initialize().
///   solve      initialize(t, x0) once, then update(t, x0[, x0dot]) every sampling period.
///   result     status(), info(), firstInput(), inputs(), states(), costates().
/// Every vector argument's size is checked: a wrong one throws std::invalid_argument naming the
/// argument, the expected and the given size (never a read or write past a buffer).
class ThreadPool;

class CmscgmresSolver {
 public:
  CmscgmresSolver(const OptimalControlProblem* problem, const SolverSettings& settings);
  ~CmscgmresSolver();
  CmscgmresSolver(const CmscgmresSolver&) = delete;
  CmscgmresSolver& operator=(const CmscgmresSolver&) = delete;

  /// The initial guess of the inputs U (N nu entries, stage i at i nu) that the next
  /// initialize() starts its Newton iterations from (zeros after construction and reset()).
  /// Drops the warm start of the continuation: the next call must be initialize().
  void setInitialGuess(ConstVecRef inputs);
  /// Solves the OCP at (t, x0) by Newton iterations (single shooting, matrix-free GMRES) from the
  /// current input guess. x0: nx entries.
  SolveInfo initialize(double t, ConstVecRef x0);
  /// One continuation update at measured state x0 (nx entries) and time t, x0's rate taken as
  /// f(x0, u_0).
  SolveInfo update(double t, ConstVecRef x0);
  /// As update(), with the measured state's rate given (nx entries; zero for a state held fixed).
  SolveInfo update(double t, ConstVecRef x0, ConstVecRef x0dot);
  /// With solver.threads > 1: wakes the workers, parked between updates, so that they are spinning
  /// when the next update starts (a parked worker takes tens of microseconds to wake, and the
  /// update's first pass would run on the caller alone). For a caller with work of its own before
  /// update(), e.g. the fleet controller's estimates and pair search; update() wakes them too.
  /// Does not allocate; a no-op without workers.
  void wakeThreads();
  /// The threads an update runs on: solver.threads with a pool, 1 without one (one block, or
  /// solver.threads 1).
  int threads() const { return pool_ ? s_.threads : 1; }

  /// What the last initialize() or update() reported (kNotInitialized before any).
  const SolveInfo& info() const { return last_info_; }
  SolveStatus status() const { return last_info_.status; }
  /// First input of the horizon: the command to apply (may lie slightly outside the bounds; clamp).
  Eigen::Map<const Vec> firstInput() const { return {u_.data(), nu_}; }
  const Vec& inputs() const { return u_; }         ///< N*nu, stage i at i*nu
  const Vec& states() const { return x_; }         ///< (N+1)*nx, x_0 (measured) at 0
  const Vec& costates() const { return lambda_; }  ///< (N+1)*nx, lambda_i at i*nx, i >= 1
  /// Drops the warm start: zero inputs and input rate. The next call must be initialize().
  void reset();
  bool initialized() const { return initialized_; }

  const SolverSettings& settings() const { return s_; }
  const OptimalControlProblem& problem() const { return *problem_; }
  int nx() const { return nx_; }
  int nu() const { return nu_; }
  int stages() const { return n_; }
  double dtau() const { return dtau_; }

 private:
  /// Test and benchmark hooks, reached through SolverTestAccess (core/src/include, private).
  friend struct SolverTestAccess;
  /// Residual pieces of the current (t, x0, U, X, Lambda); fills the internal F buffers.
  double residualNorm(double t, ConstVecRef x0);
  /// Condensed operator A(W) at the current point (after residualNorm/update set it up): for tests.
  void condensedProduct(double t, ConstVecRef x0, ConstVecRef x0dot, ConstVecRef w, VecRef out);
  /// Fu of a single-shooting roll-out from x0 with inputs `u` (X, Lambda exact): for tests/Newton.
  void singleShootingFu(double t, ConstVecRef x0, ConstVecRef u, VecRef fu);
  /// Throws std::invalid_argument "CmscgmresSolver::<where>: <what> must have <want> entries
  /// (<why>), got <got>", and std::logic_error if the problem's sizes changed since setup.
  void checkSize(const char* where, const char* what, Eigen::Index got, int want,
                 const char* why) const;
  void checkProblemSizes(const char* where) const;
  void computeResiduals(double t);
  /// The single-shooting cost sum_i L(x_i, u_i) dtau + phi(x_N) of the trajectory (x, u) from t.
  double singleShootingCost(double t, const Vec& x, const Vec& u) const;
  /// One continuation step at the stored x0 (x_ head) with state rate x0dot, applying dt, with at
  /// most kmax GMRES iterations.
  SolveStatus continuationStep(double t, ConstVecRef x0dot, double dt, int kmax, VecRef w,
                               int* iterations, double* gmres_residual);
  /// ||F|| at (t + dt, x0 + dt x0dot) for the current solution.
  double residualAtPrediction(double t, ConstVecRef x0dot);
  /// Converged mode: Newton iterations on the single-shooting OCP at the predicted point from
  /// `start` (the update's start) until info->residual <= tolerance or the budget is spent.
  template <class TimePoint>
  void convergeWithinBudget(double t, ConstVecRef x0dot, TimePoint start, SolveInfo* info);
  /// Copies x0 into the solution's first state with every yaw angle unwrapped to within pi of the
  /// previous one, so that a measured yaw crossing +-pi does not open a 2 pi defect in X.
  void setInitialState(ConstVecRef x0);
  /// Roll out from x_start with inputs uin, subtracting defect_scale * (Fx, Flambda) per stage;
  /// writes states xo, costates lo and Fu into fuo.
  void rollout(double t, ConstVecRef x_start, ConstVecRef uin, double defect_scale, VecRef xo,
               VecRef lo, VecRef fuo);
  /// Matrix-free GMRES from the initial guess x (warm start), at most kmax iterations, fewer once
  /// ||b - A x|| <= tolerance ||b||. An op returning bool may refuse a product (false): the
  /// solve stops there and sets *cut (when given).
  template <class Op>
  SolveStatus gmres(Op&& op, ConstVecRef b, VecRef x, int kmax, double tolerance,
                    GmresWorkspace& ws, int* iters, double* final_residual, bool* cut = nullptr);

  const OptimalControlProblem* problem_;
  SolverSettings s_;
  int nx_, nu_, n_;
  double dtau_;
  bool initialized_ = false;
  std::vector<int> angle_indices_;  ///< yaw states of all blocks in the stacked state
  /// The models' data per stage (ProblemData), filled by the forward pass of a roll-out for
  /// its backward pass.
  ProblemData data_;
  double* stageCache(int i) { return data_.stage(i); }
  // Solution: U, X, Lambda and the input rate W (GMRES warm start).
  Vec u_, x_, lambda_, w_;
  // Residuals at the current point.
  Vec fx_, fl_, fu_;
  // Workspace (sized once).
  Vec stage_x0_, zero_nx_, w_corr_, u_backup_, x_backup_, l_backup_;
  Vec x0dot_, x0p_, u_trial_, x1_, l1_, fu1_, x2_, l2_, fu2_, b_, dx_, hx_;
  /// Gradients of the stage-batched terms at stages 1..N-1 (OptimalControlProblem::
  /// stageBatchedGradients), between the forward and the backward pass; empty without such terms.
  Vec batched_gx_;
  /// Fills batched_gx_ for the states x (stage i at i * nx); returns it, or null without
  /// stage-batched terms.
  const double* batchedGradients(double t, const double* x);
  /// How batchedGradients evaluates the terms that linearise: anew, anew and storing their
  /// expansion (the continuation's base roll-out), or by that expansion (its products).
  enum class BatchedMode { kExact, kLinearize, kLinearized };
  BatchedMode batched_mode_ = BatchedMode::kExact;
  Vec batched_linearization_;  ///< the expansion data; empty when nothing linearises
  /// The continuation's base roll-out (x1_, l1_, fu1_ at U from x0p_), storing the expansion.
  void baseRollout(double t, double defect_scale);
  template <bool kBatched>
  void hamiltonianGradientAt(int i, double t, const double* x, const double* u, const double* l,
                             double* hx, double* hu, const double* gb);
  GmresWorkspace gmres_ws_, init_ws_;
  /// Converged mode: the measured and the predicted first state.
  Vec x_measured_, x_predicted_;
  /// The hard input box per stage (OptimalControlProblem::inputBox, stacked like U), the mask of
  /// the inputs not held at a bound and its product with a GMRES vector.
  Vec box_lo_, box_hi_, free_, masked_;
  bool inBox(const Vec& u) const;
  double boxResidual(const Vec& u, const Vec& fu) const;
  /// The budget's first estimate of a roll-out's time [us]: the last iterating update's least.
  double rollout_us_ = 0.0;
  /// Converged mode's saddle test: the least eigenvalue of dFu/dU on the free inputs at (u_, fu_)
  /// by at most k Lanczos steps (init_ws_ as the basis; warm: started from d), its Ritz vector
  /// (unit, free inputs only) in d; counts the roll-outs. +inf when no input is free.
  double leastFreeCurvature(double t1, int k, bool warm, VecRef d, int* rollouts);
  /// The stationary point left along negative curvature, kept if no minimum was reached.
  Vec u_saddle_, x_saddle_, l_saddle_, fu_saddle_, curvature_dir_;
  /// The last saddle test's least curvature and the updates since it and since the last full
  /// one (it is skipped or started warm while the point continues a tested minimum).
  double last_curvature_ = -std::numeric_limits<double>::infinity();
  int updates_since_test_ = 0, updates_since_full_test_ = 0;
  SolveInfo last_info_;  ///< what the last initialize() or update() returned

  // solver.threads > 1 (docs/design.md, "Threads").
  /// One thread's share: blocks [b0, b1) (states [x0, x1), inputs [u0, u1)) in the passes, the
  /// stage-batched terms' stages 1 + [k0, k1) between them; the per-stage terms inside its
  /// blocks, in the problem's order; its terminal gradient (a whole state's, its segment used)
  /// and where its part of the batched terms' expansion starts; its own f and H_x scratch (nx
  /// each, its blocks' entries used): in one shared vector the cache line at the parts' border
  /// moved between the cores at every stage, which costs the other core's access time.
  struct ThreadPart {
    int b0 = 0, b1 = 0, x0 = 0, x1 = 0, u0 = 0, u1 = 0, k0 = 0, k1 = 0;
    std::vector<const CostTerm*> local, terminal;  ///< terminal: its blocks' terminal terms
    Vec phix, dx, hx;
    int linearization_offset = 0;
  };
  /// One roll-out (residual false: X, Lambda, Fu from x_start and U with defect_scale) or the
  /// residuals of the stored point (residual true: Fx, Flambda, Fu), as a job of the pool.
  struct Pass {
    CmscgmresSolver* solver;
    double t, s;
    const double* x_start;
    const double* u;
    double* x;
    double* l;
    double* fu;
    bool residual;
  };
  void setUpThreads();
  void runPass(const Pass& pass);
  /// `thread`: the caller 0, the workers 1.. (the part it tries first).
  void workOnPass(std::uint64_t generation, int thread);
  /// Phase 0 (forward), 1 (between) or 2 (terminal and costates) of part `index`.
  void passPhase(const Pass& pass, int index, int phase);
  void forwardOfPart(const Pass& p, ThreadPart& part);
  void betweenOfPart(const Pass& p, const ThreadPart& part, bool batched);
  void backwardOfPart(const Pass& p, ThreadPart& part, bool batched, int x0, int len, double s,
                      const double* u, const double* x, double* l, double* fl, double* hx);
  void serialBackward(const Pass& p, bool batched);
  static void passJob(void* solver, int thread);
  /// The pass being run and its number; per part the last phase claimed and the last one done
  /// (pass * 4 + phase + 1, workOnPass), each part's pair on a cache line of its own.
  Pass pass_{};
  std::uint64_t pass_count_ = 0;
  alignas(64) std::atomic<std::uint64_t> pass_generation_{0};
  struct alignas(64) PartSync {
    std::atomic<std::uint64_t> claimed{0}, done{0};
  };
  std::unique_ptr<PartSync[]> part_sync_;
  bool between_phase_ = false;  ///< phase 1 has work (stage-batched or coupled terms)
  std::unique_ptr<ThreadPool> pool_;
  std::vector<ThreadPart> parts_;
  /// The per-stage terms that span blocks: with any, the costate pass runs on one thread.
  std::vector<const CostTerm*> coupled_;
  /// A stage-batched term is not reentrant: the work between the passes runs on one thread.
  bool between_on_one_thread_ = false;
  /// A terminal term spans blocks: every thread evaluates the whole terminal gradient.
  bool terminal_coupled_ = false;
  bool linearizes_ = false;  ///< some stage-batched term linearises (batched_linearization_)
  Vec part_linearization_;   ///< the parts' expansions, ThreadPart::linearization_offset each
};

}  // namespace fleetmpc
