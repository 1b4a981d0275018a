#include "fleetmpc/core/cmscgmres.hpp"

#include "fleetmpc/core/thread_pool.hpp"

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif
#include <thread>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <type_traits>

namespace fleetmpc {
namespace {

inline void spinPause() {
#if defined(__x86_64__) || defined(__i386__)
  _mm_pause();
#endif
}

std::string num(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

void requirePositive(const char* field, double v) {
  if (!(std::isfinite(v) && v > 0.0)) {
    throw std::invalid_argument(std::string("SolverSettings.") + field +
                                " must be finite and > 0, got " + num(v));
  }
}

void requireAtLeastOne(const char* field, int v) {
  if (v < 1) {
    throw std::invalid_argument(std::string("SolverSettings.") + field + " must be >= 1, got " +
                                std::to_string(v));
  }
}

}  // namespace

void SolverSettings::validate() const {
  requirePositive("horizon", horizon);
  requireAtLeastOne("stages", stages);
  requirePositive("fd_step", fd_step);
  requireAtLeastOne("kmax", kmax);
  if (!(gmres_tolerance >= 0.0 && gmres_tolerance < 1.0)) {
    throw std::invalid_argument("SolverSettings.gmres_tolerance must be in [0, 1), got " +
                                num(gmres_tolerance));
  }
  requirePositive("zeta", zeta);
  requirePositive("sampling_period", sampling_period);
  requireAtLeastOne("init_max_iterations", init_max_iterations);
  requirePositive("init_tolerance", init_tolerance);
  requireAtLeastOne("init_kmax", init_kmax);
  requirePositive("divergence_residual", divergence_residual);
  if (max_correctors < 0) {
    throw std::invalid_argument("SolverSettings.max_correctors must be >= 0, got " +
                                std::to_string(max_correctors));
  }
  requirePositive("corrector_threshold", corrector_threshold);
  requireAtLeastOne("corrector_kmax", corrector_kmax);
  if (!(std::isfinite(time_budget) && time_budget >= 0.0)) {
    throw std::invalid_argument("SolverSettings.time_budget must be finite and >= 0, got " +
                                num(time_budget));
  }
  requirePositive("tolerance", tolerance);
  if (threads < 1 || threads > 64) {
    throw std::invalid_argument("SolverSettings.threads must be in [1, 64], got " +
                                std::to_string(threads));
  }
  if (mode != SolverMode::kContinuation && mode != SolverMode::kConverged) {
    throw std::invalid_argument("SolverSettings.mode is not a SolverMode, got " +
                                std::to_string(static_cast<int>(mode)));
  }
  if (fd_step * zeta >= 1.0) {
    throw std::invalid_argument("SolverSettings: fd_step * zeta must be < 1, got " +
                                num(fd_step * zeta));
  }
}

const char* toString(SolveStatus s) {
  switch (s) {
    case SolveStatus::kOk:
      return "ok";
    case SolveStatus::kNonFinite:
      return "non_finite";
    case SolveStatus::kGmresBreakdown:
      return "gmres_breakdown";
    case SolveStatus::kDiverged:
      return "diverged";
    case SolveStatus::kNotInitialized:
      return "not_initialized";
    case SolveStatus::kInaccurate:
      return "inaccurate";
  }
  return "unknown";
}

const char* toString(SolverMode m) {
  switch (m) {
    case SolverMode::kContinuation:
      return "continuation";
    case SolverMode::kConverged:
      return "converged";
  }
  return "unknown";
}

double estimatedSolverBytes(int nx, int nu, int data_size, const SolverSettings& s) {
  const double n = s.stages, nxs = (n + 1) * nx, nus = n * nu;
  const auto gmres = [&](int kmax) {
    const double k = std::min<double>(kmax, nus);
    return nus * (k + 1) + (k + 1) * k + 2 * nus + 4 * k;  // basis, Hessenberg, r, w, Givens
  };
  // With threads: the coupled terms' gradients per stage and a terminal gradient per thread.
  const double threads = s.threads > 1 ? n * (nx + nu) + s.threads * nx : 0.0;
  const double doubles = 12 * nxs + 12 * nus + (n + 2) * nx + n * data_size + gmres(s.kmax) +
                         gmres(s.init_kmax) + threads;
  return doubles * sizeof(double);
}

void GmresWorkspace::resize(int n, int k) {
  basis = Mat::Zero(n, k + 1);
  hessenberg = Mat::Zero(k + 1, k);
  givens_c = Vec::Zero(k);
  givens_s = Vec::Zero(k);
  g = Vec::Zero(k + 1);
  y = Vec::Zero(k);
  r = Vec::Zero(n);
  w = Vec::Zero(n);
}

CmscgmresSolver::CmscgmresSolver(const OptimalControlProblem* problem,
                                 const SolverSettings& settings)
    : problem_(problem), s_(settings) {
  if (!problem_) throw std::invalid_argument("CmscgmresSolver: null problem");
  s_.validate();
  nx_ = problem_->nx();
  nu_ = problem_->nu();
  n_ = s_.stages;
  if (nu_ < 1) throw std::invalid_argument("CmscgmresSolver: the problem has no inputs");
  for (const CostTermPtr& c : problem_->costs()) c->checkSizes(nx_, nu_);
  const double bytes = estimatedSolverBytes(nx_, nu_, problem_->dataSize(), s_);
  if (bytes > kMaxSolverBytes) {
    throw std::invalid_argument("CmscgmresSolver: the workspace would need " +
                                num(bytes / (1024.0 * 1024.0)) + " MiB, more than the limit of " +
                                num(kMaxSolverBytes / (1024.0 * 1024.0)) + " MiB");
  }
  dtau_ = s_.horizon / n_;
  const int nxs = (n_ + 1) * nx_, nus = n_ * nu_;
  for (Vec* v : {&x_, &lambda_, &fx_, &fl_, &x1_, &l1_, &x2_, &l2_}) *v = Vec::Zero(nxs);
  for (Vec* v : {&u_, &w_, &fu_, &u_trial_, &fu1_, &fu2_, &b_}) *v = Vec::Zero(nus);
  for (Vec* v : {&x0dot_, &x0p_, &dx_, &hx_, &stage_x0_, &zero_nx_, &x_measured_, &x_predicted_}) {
    *v = Vec::Zero(nx_);
  }
  if (problem_->hasStageBatchedTerms()) {
    batched_gx_ = Vec::Zero(std::max(n_ - 1, 1) * nx_);
    if (s_.linearized_products && n_ >= 2) {
      linearizes_ = problem_->stageBatchedLinearizationSize(n_ - 1) > 0;
      // With threads each part keeps its own (setUpThreads).
      if (s_.threads == 1) {
        batched_linearization_ = Vec::Zero(problem_->stageBatchedLinearizationSize(n_ - 1));
      }
    }
  }
  w_corr_ = Vec::Zero(nus);
  masked_ = Vec::Zero(nus);
  free_ = Vec::Zero(nus);
  box_lo_ = Vec::Zero(nus);
  box_hi_ = Vec::Zero(nus);
  {
    Vec lo(nu_), hi(nu_);
    problem_->inputBox(lo, hi);
    for (int i = 0; i < n_; ++i) {
      box_lo_.segment(i * nu_, nu_) = lo;
      box_hi_.segment(i * nu_, nu_) = hi;
    }
  }
  u_backup_ = Vec::Zero(nus);
  x_backup_ = Vec::Zero(nxs);
  l_backup_ = Vec::Zero(nxs);
  for (Vec* v : {&u_saddle_, &fu_saddle_, &curvature_dir_}) *v = Vec::Zero(nus);
  for (Vec* v : {&x_saddle_, &l_saddle_}) *v = Vec::Zero(nxs);
  for (const auto& b : problem_->blocks()) {
    if (b.model->yawIndex() >= 0) angle_indices_.push_back(b.x_offset + b.model->yawIndex());
  }
  data_ = problem_->createData(n_);
  gmres_ws_.resize(nus, std::min(s_.kmax, nus));
  init_ws_.resize(nus, std::min(s_.init_kmax, nus));
  // One block (a single drone) has nothing to split: no pool.
  if (s_.threads > 1 && problem_->blocks().size() >= 2) setUpThreads();
}

// The workers first: they may still be reading the pass's counters.
CmscgmresSolver::~CmscgmresSolver() {
  pool_.reset();
}

// The threads' shares (docs/design.md, "Threads"): contiguous ranges of blocks of about equal
// size (nx + nu) for the two passes; the stages evenly for the terms between them.
void CmscgmresSolver::setUpThreads() {
  const int threads = s_.threads;
  const auto& blocks = problem_->blocks();
  const int nb = static_cast<int>(blocks.size());
  parts_.assign(threads, ThreadPart{});
  long long total = 0;
  for (const auto& b : blocks) total += b.model->nx() + b.model->nu();
  long long sum = 0;
  int b = 0;
  for (int t = 0; t < threads; ++t) {
    ThreadPart& p = parts_[t];
    p.b0 = b;
    const long long until = total * (t + 1) / threads;
    // A block goes to the thread its middle falls in.
    while (b < nb) {
      const int w = blocks[b].model->nx() + blocks[b].model->nu();
      if (t < threads - 1 && 2 * sum + w > 2 * until) break;
      sum += w;
      ++b;
    }
    p.b1 = b;
    p.x0 = p.b0 < nb ? blocks[p.b0].x_offset : nx_;
    p.u0 = p.b0 < nb ? blocks[p.b0].u_offset : nu_;
    p.x1 = p.b1 < nb ? blocks[p.b1].x_offset : nx_;
    p.u1 = p.b1 < nb ? blocks[p.b1].u_offset : nu_;
    // The stages' remainder goes to the first threads: the caller's part is the faster one (its
    // core wrote the inputs the passes read and reads the part's Fu after them).
    const int batched = std::max(n_ - 1, 0), q = batched / threads, r = batched % threads;
    p.k0 = t * q + std::min(t, r);
    p.k1 = p.k0 + q + (t < r ? 1 : 0);
    p.phix = Vec::Zero(nx_);
    p.dx = Vec::Zero(nx_);
    p.hx = Vec::Zero(nx_);
  }
  const auto owner_of = [&](const CostTerm& c) {
    int xb = 0, xe = 0, ub = 0, ue = 0;
    if (!c.footprint(&xb, &xe, &ub, &ue)) return -1;
    for (int i = 0; i < nb; ++i) {
      const auto& bl = blocks[i];
      const bool x_in = xe <= xb || (xb >= bl.x_offset && xe <= bl.x_offset + bl.model->nx());
      const bool u_in = ue <= ub || (ub >= bl.u_offset && ue <= bl.u_offset + bl.model->nu());
      if (x_in && u_in) return i;
    }
    return -1;
  };
  const auto part_of = [&](int block) -> ThreadPart& {
    for (ThreadPart& p : parts_) {
      if (block >= p.b0 && block < p.b1) return p;
    }
    return parts_.back();  // not reached: the parts tile the blocks
  };
  for (const CostTermPtr& c : problem_->costs()) {
    if (!c->hasTerminal()) continue;
    const int owner = owner_of(*c);
    if (owner < 0) {
      terminal_coupled_ = true;
    } else {
      part_of(owner).terminal.push_back(c.get());
    }
  }
  // The per-stage terms inside one block go to its thread (in the problem's order); with others
  // the costate pass is serial (serialBackward).
  const auto& local = problem_->localCosts();
  for (std::size_t i = 0; i < local.size(); ++i) {
    part_of(problem_->localCostBlocks()[i]).local.push_back(local[i].get());
  }
  for (const CostTermPtr& c : problem_->coupledCosts()) coupled_.push_back(c.get());
  for (const CostTermPtr& c : problem_->stageBatchedCosts()) {
    if (!c->reentrant()) between_on_one_thread_ = true;
  }
  if (between_on_one_thread_) {
    for (ThreadPart& p : parts_) p.k0 = p.k1 = 0;
    parts_[0].k1 = std::max(n_ - 1, 0);
  }
  if (linearizes_) {
    int size = 0;
    for (ThreadPart& p : parts_) {
      p.linearization_offset = size;
      size += problem_->stageBatchedLinearizationSizePart(p.k1 - p.k0, n_ - 1);
    }
    part_linearization_ = Vec::Zero(size);
  }
  between_phase_ = batched_gx_.size() > 0 && n_ >= 2;
  part_sync_ = std::make_unique<PartSync[]>(threads);
  pool_ = std::make_unique<ThreadPool>(threads);
}

// Several posts may wake a worker once (wakeThreads, then the first pass): it joins every pass
// started meanwhile, since the post it saw may have been an earlier one's.
void CmscgmresSolver::passJob(void* solver, int thread) {
  auto* self = static_cast<CmscgmresSolver*>(solver);
  std::uint64_t generation = self->pass_generation_.load(std::memory_order_acquire);
  for (;;) {
    self->workOnPass(generation, thread);
    const std::uint64_t now = self->pass_generation_.load(std::memory_order_acquire);
    if (now == generation) return;
    generation = now;
  }
}

// A pass's parts are claimed, phase by phase, by whichever thread comes first, each thread trying
// its own part before the others': the caller does those no worker has taken, so that a worker the
// scheduler has not run yet (a loaded machine) delays nothing, and which thread ran a part does
// not change its arithmetic. On time, thread t runs part t of every phase, so a block's states,
// stage caches and costates stay in one core's cache. A phase's number (pass * 4 + phase + 1)
// only grows, so a late thread finds every part of an old pass claimed and done, and falls
// through. Each part's claim and done words have a cache line of their own: a barrier costs a
// line transfer per part, and no thread's claim invalidates a line another spins on.
void CmscgmresSolver::workOnPass(std::uint64_t generation, int thread) {
  if (generation == 0) return;  // woken before the first pass (wakeThreads)
  const std::uint64_t base = generation * 4 + 1;
  const int threads = static_cast<int>(parts_.size());
  for (int phase = 0; phase < 3; ++phase) {
    if (phase == 1 && !between_phase_) continue;
    const std::uint64_t seq = base + phase;
    // With per-stage terms spanning blocks the costate pass is one part (serialBackward).
    const int parts = phase == 2 && !coupled_.empty() ? 1 : threads;
    for (int k = 0; k < parts; ++k) {
      const int j = (thread + k) % parts;
      std::atomic<std::uint64_t>& claimed = part_sync_[j].claimed;
      std::uint64_t v = claimed.load(std::memory_order_acquire);
      if (v >= seq || !claimed.compare_exchange_strong(v, seq, std::memory_order_acq_rel)) continue;
      passPhase(pass_, j, phase);
      part_sync_[j].done.store(seq, std::memory_order_release);
    }
    // The parts others claimed: running now (a claim is made by a running thread).
    for (int j = 0; j < parts; ++j) {
      const std::atomic<std::uint64_t>& done = part_sync_[j].done;
      for (int spin = 0; done.load(std::memory_order_acquire) < seq; ++spin) {
        if (spin < 4096) {
          spinPause();
        } else {
          std::this_thread::yield();
        }
      }
    }
  }
}

void CmscgmresSolver::runPass(const Pass& pass) {
  const std::uint64_t generation = ++pass_count_;
  pass_ = pass;
  pass_generation_.store(generation, std::memory_order_release);
  pool_->post(&CmscgmresSolver::passJob, this);
  workOnPass(generation, 0);
}

void CmscgmresSolver::wakeThreads() {
  if (pool_) pool_->post(&CmscgmresSolver::passJob, this);
}

void CmscgmresSolver::checkProblemSizes(const char* where) const {
  if (problem_->nx() != nx_ || problem_->nu() != nu_) {
    throw std::logic_error(std::string("CmscgmresSolver::") + where +
                           ": the problem changed size after setup (nx " + std::to_string(nx_) +
                           " -> " + std::to_string(problem_->nx()) + ", nu " + std::to_string(nu_) +
                           " -> " + std::to_string(problem_->nu()) + "); build a new solver");
  }
}

void CmscgmresSolver::checkSize(const char* where, const char* what, Eigen::Index got, int want,
                                const char* why) const {
  if (got != want) {
    throw std::invalid_argument(std::string("CmscgmresSolver::") + where + ": " + what +
                                " must have " + std::to_string(want) + " entries (" + why +
                                "), got " + std::to_string(got));
  }
}

void CmscgmresSolver::setInitialGuess(ConstVecRef inputs) {
  checkProblemSizes("setInitialGuess");
  checkSize("setInitialGuess", "inputs", inputs.size(), n_ * nu_, "stages * nu");
  u_ = inputs;
  w_.setZero();
  initialized_ = false;
}

void CmscgmresSolver::reset() {
  last_info_ = SolveInfo{};
  u_.setZero();
  w_.setZero();
  x_.setZero();
  lambda_.setZero();
  initialized_ = false;
  // The saddle test's memory belongs to the solution reset here: the next update tests in full.
  last_curvature_ = -std::numeric_limits<double>::infinity();
  updates_since_test_ = updates_since_full_test_ = 0;
}

void CmscgmresSolver::setInitialState(ConstVecRef x0) {
  for (int i : angle_indices_) hx_[i] = x_[i] + wrapAngle(x0[i] - x_[i]);
  x_.head(nx_) = x0;
  for (int i : angle_indices_) x_[i] = hx_[i];
}

namespace {

// out = a + alpha b - s c over one stage (n doubles); with s = 0, c is not read (a single-shooting
// roll-out must not pick up NaN from stale defects). The ranges never overlap (restrict: no
// run-time alias checks). N > 0: compile-time size.
// a b + c, as an FMA where the target has one. Spelled out because the compiler contracts a
// written a + alpha b - s c to FMAs one way or another depending on the code it is inlined into:
// the threads' passes (solver.threads) then differed from the serial ones in the last bit.
inline double mulAdd(double a, double b, double c) {
#ifdef __FMA__
  return std::fma(a, b, c);
#else
  return a * b + c;
#endif
}

template <int N>
inline void stageCombineN(double* __restrict out, const double* __restrict a, double alpha,
                          const double* __restrict b, double s, const double* __restrict c, int n) {
  const int m = N > 0 ? N : n;
  if constexpr (N == 6) {  // one drone: only the serial path runs it (no pool for one block)
    if (s == 0.0) {
      for (int k = 0; k < m; ++k) out[k] = a[k] + alpha * b[k];
      return;
    }
    for (int k = 0; k < m; ++k) out[k] = a[k] + alpha * b[k] - s * c[k];
    return;
  }
  if (s == 0.0) {
    for (int k = 0; k < m; ++k) out[k] = mulAdd(alpha, b[k], a[k]);
    return;
  }
  for (int k = 0; k < m; ++k) out[k] = mulAdd(-s, c[k], mulAdd(alpha, b[k], a[k]));
}

// A drone's stage (n = 6) at a compile-time size: the generic vector loop's peeling and remainder
// cost several times its arithmetic there.
inline void stageCombine(double* __restrict out, const double* __restrict a, double alpha,
                         const double* __restrict b, double s, const double* __restrict c, int n) {
  if (n == 6) {
    stageCombineN<6>(out, a, alpha, b, s, c, n);
  } else {
    stageCombineN<0>(out, a, alpha, b, s, c, n);
  }
}

}  // namespace

// H_x (into hx) and H_u of stage i of the stacked trajectories x, u, lambda; gb: the stage-batched
// terms' gradients at stages 1..N-1 (batchedGradients), or null.
// Inlined into the two recursions (a call per stage cost paper_square 5 % of its instructions).
template <bool kBatched>
__attribute__((always_inline)) inline void CmscgmresSolver::hamiltonianGradientAt(
    int i, double t, const double* x, const double* u, const double* l, double* hx, double* hu,
    const double* gb) {
  using SG = OptimalControlProblem::StateGradient;
  const int nx = nx_;
  const SG which = i == 0 ? SG::kNone : (kBatched ? SG::kExceptStageBatched : SG::kFull);
  problem_->hamiltonianGradientKernel(t + i * dtau_, x + i * nx, u + i * nu_, l + (i + 1) * nx, hx,
                                      hu, stageCache(i), which);
  if (kBatched && i >= 1) {
    const double* g = gb + (i - 1) * nx;
    for (int k = 0; k < nx; ++k) hx[k] += g[k];
  }
}

// Residuals of the discretised optimality conditions (docs/design.md) at the stored point.
// Raw loops over the stage vectors: at nx = 6 an Eigen segment expression costs more in set-up than
// its arithmetic.
void CmscgmresSolver::computeResiduals(double t) {
  if (pool_) {
    runPass({this, t, 1.0, nullptr, u_.data(), x_.data(), lambda_.data(), fu_.data(), true});
    return;
  }
  const int nx = nx_, nu = nu_;
  const double* x = x_.data();
  const double* u = u_.data();
  const double* l = lambda_.data();
  double* fx = fx_.data();
  double* fl = fl_.data();
  double* dx = dx_.data();
  double* hx = hx_.data();
  for (int i = 0; i < n_; ++i) {
    const double* xi = x + i * nx;
    problem_->dynamicsKernel(xi, u + i * nu, dx, stageCache(i));
    double* f = fx + (i + 1) * nx;
    stageCombine(f, xi, dtau_, dx, 1.0, xi + nx, nx);
  }
  problem_->terminalGradient(t + s_.horizon, x_.segment(n_ * nx, nx), hx_);
  for (int k = 0; k < nx; ++k) fl[n_ * nx + k] = hx[k] - l[n_ * nx + k];
  const double* gb = batchedGradients(t, x);
  // The backward pass compiled twice, with and without stage-batched terms: a test per stage cost
  // the single drone 3 % of its instructions.
  const auto backward = [&](auto batched) {
    for (int i = n_ - 1; i >= 0; --i) {
      // H_x of stage 0 is never used (its state is the measurement): state-only terms skip it.
      hamiltonianGradientAt<decltype(batched)::value>(i, t, x, u, l, hx, fu_.data() + i * nu, gb);
      if (i >= 1) {
        stageCombine(fl + i * nx, l + (i + 1) * nx, dtau_, hx, 1.0, l + i * nx, nx);
      }
    }
  };
  gb ? backward(std::true_type{}) : backward(std::false_type{});
}

// The state-only terms that batch stages, at stages 1..N-1 at once (stage 0's H_x is not used).
const double* CmscgmresSolver::batchedGradients(double t, const double* x) {
  if (batched_gx_.size() == 0 || n_ < 2) return nullptr;
  const BatchedMode mode = batched_linearization_.size() == 0 ? BatchedMode::kExact : batched_mode_;
  if (mode == BatchedMode::kLinearize) {
    problem_->linearizeStageBatched(t + dtau_, dtau_, x + nx_, n_ - 1, batched_gx_.data(),
                                    batched_linearization_.data());
  } else if (mode == BatchedMode::kLinearized) {
    problem_->linearizedStageBatchedGradients(t + dtau_, dtau_, x + nx_, n_ - 1,
                                              batched_linearization_.data(), batched_gx_.data());
  } else {
    problem_->stageBatchedGradients(t + dtau_, dtau_, x + nx_, n_ - 1, batched_gx_.data());
  }
  return batched_gx_.data();
}

// Forward state and backward costate recursions with the defects scaled by defect_scale:
// x_{i+1} = x_i + f dtau - s Fx_{i+1},  lambda_i = lambda_{i+1} + H_x dtau - s Flambda_i.
// With s = 1 - h zeta the defects of the trial trajectory are those of the current one shrunk at
// the continuation rate (condensing); with s = 0 it is a single-shooting roll-out.
void CmscgmresSolver::rollout(double t, ConstVecRef x_start, ConstVecRef uin, double defect_scale,
                              VecRef xo, VecRef lo, VecRef fuo) {
  if (pool_) {
    runPass({this, t, defect_scale, x_start.data(), uin.data(), xo.data(), lo.data(), fuo.data(),
             false});
    return;
  }
  const int nx = nx_, nu = nu_;
  const double s = defect_scale;
  const double* u = uin.data();
  const double* fx = fx_.data();
  const double* fl = fl_.data();
  double* x = xo.data();
  double* l = lo.data();
  double* fu = fuo.data();
  double* dx = dx_.data();
  double* hx = hx_.data();
  std::copy(x_start.data(), x_start.data() + nx, x);
  for (int i = 0; i < n_; ++i) {
    const double* xi = x + i * nx;
    double* xn = x + (i + 1) * nx;
    problem_->dynamicsKernel(xi, u + i * nu, dx, stageCache(i));
    const double* d = fx + (i + 1) * nx;
    stageCombine(xn, xi, dtau_, dx, s, d, nx);
  }
  problem_->terminalGradient(t + s_.horizon, xo.segment(n_ * nx, nx), hx_);
  for (int k = 0; k < nx; ++k)
    l[n_ * nx + k] = s == 0.0 ? hx[k] : mulAdd(-s, fl[n_ * nx + k], hx[k]);
  const double* gb = batchedGradients(t, x);
  const auto backward = [&](auto batched) {  // as in computeResiduals
    for (int i = n_ - 1; i >= 0; --i) {
      hamiltonianGradientAt<decltype(batched)::value>(i, t, x, u, l, hx, fu + i * nu, gb);
      if (i >= 1) {
        stageCombine(l + i * nx, l + (i + 1) * nx, dtau_, hx, s, fl + i * nx, nx);
      }
    }
  };
  gb ? backward(std::true_type{}) : backward(std::false_type{});
}

// One thread's share of a pass (runPass): the forward recursion of its blocks, then (after a
// barrier: they need every block's states) the stage-batched and coupled terms on its stages,
// then (another barrier) the costate recursion of its blocks. Per block the same arithmetic in
// the same order as rollout() and computeResiduals(): the per-stage terms inside a block after
// its models' products, the batched terms' gradient last.
void CmscgmresSolver::passPhase(const Pass& p, int index, int phase) {
  ThreadPart& part = parts_[index];
  const bool batched = batched_gx_.size() > 0 && n_ >= 2;
  if (phase == 0) {
    if (!p.residual) std::copy(p.x_start + part.x0, p.x_start + part.x1, p.x + part.x0);
    forwardOfPart(p, part);
  } else if (phase == 1) {
    betweenOfPart(p, part, batched);
  } else if (!coupled_.empty()) {
    serialBackward(p, batched);
  } else {
    backwardOfPart(p, part, batched, part.x0, part.x1 - part.x0, p.residual ? 1.0 : p.s, p.u, p.x,
                   p.l, fl_.data(), part.hx.data());
  }
}

// The parts use the loop (stageCombineN<0>) whatever their size: the serial passes do for every
// problem with more than one block, the only ones with a pool.
void CmscgmresSolver::forwardOfPart(const Pass& p, ThreadPart& part) {
  const int nx = nx_, nu = nu_, x0 = part.x0, len = part.x1 - part.x0;
  const double s = p.residual ? 1.0 : p.s;
  const double* u = p.u;
  double* x = p.x;
  double* fx = fx_.data();
  double* dx = part.dx.data();
  for (int i = 0; i < n_; ++i) {
    const double* xi = x + i * nx;
    problem_->dynamicsKernelBlocks(xi, u + i * nu, dx, stageCache(i), part.b0, part.b1);
    const int o = (i + 1) * nx + x0;
    if (p.residual) {
      stageCombineN<0>(fx + o, xi + x0, dtau_, dx + x0, 1.0, x + o, len);
    } else {
      stageCombineN<0>(x + o, xi + x0, dtau_, dx + x0, s, fx + o, len);
    }
  }
}

void CmscgmresSolver::betweenOfPart(const Pass& p, const ThreadPart& part, bool batched) {
  if (!batched || part.k1 <= part.k0) return;
  const int nx = nx_, k0 = part.k0;
  const BatchedMode mode = linearizes_ ? batched_mode_ : BatchedMode::kExact;
  double* data = linearizes_ ? part_linearization_.data() + part.linearization_offset : nullptr;
  problem_->stageBatchedGradientsPart(p.t + dtau_ * (k0 + 1), dtau_, p.x + (k0 + 1) * nx,
                                      part.k1 - k0, n_ - 1, batched_gx_.data() + k0 * nx,
                                      mode == BatchedMode::kLinearize ? data : nullptr,
                                      mode == BatchedMode::kLinearized ? data : nullptr);
}

// The costate pass of rollout() and computeResiduals() on one thread, the stage-batched terms'
// gradients from phase 1: a per-stage term spanning blocks (the right-hand rule, a moving
// obstacle) adds to several blocks' H_x in the serial order, which no split over blocks keeps
// (summed apart its rounding differed, and a swap's closed loop amplified that to metres).
void CmscgmresSolver::serialBackward(const Pass& p, bool batched) {
  const int nx = nx_, nu = nu_;
  const double s = p.residual ? 1.0 : p.s;
  const double* x = p.x;
  double* l = p.l;
  double* fl = fl_.data();
  double* hx = hx_.data();
  problem_->terminalGradient(p.t + s_.horizon, Eigen::Map<const Vec>(x + n_ * nx, nx), hx_);
  for (int k = 0; k < nx; ++k) {
    const int o = n_ * nx + k;
    if (p.residual) {
      fl[o] = hx[k] - l[o];
    } else {
      l[o] = s == 0.0 ? hx[k] : mulAdd(-s, fl[o], hx[k]);
    }
  }
  const double* gb = batched ? batched_gx_.data() : nullptr;
  const auto backward = [&](auto with_batched) {
    for (int i = n_ - 1; i >= 0; --i) {
      hamiltonianGradientAt<decltype(with_batched)::value>(i, p.t, x, p.u, l, hx, p.fu + i * nu,
                                                           gb);
      if (i == 0) break;
      if (p.residual) {
        stageCombine(fl + i * nx, l + (i + 1) * nx, dtau_, hx, 1.0, l + i * nx, nx);
      } else {
        stageCombine(l + i * nx, l + (i + 1) * nx, dtau_, hx, s, fl + i * nx, nx);
      }
    }
  };
  gb ? backward(std::true_type{}) : backward(std::false_type{});
}

void CmscgmresSolver::backwardOfPart(const Pass& p, ThreadPart& part, bool batched, int x0, int len,
                                     double s, const double* u, const double* x, double* l,
                                     double* fl, double* hx) {
  const int nx = nx_, nu = nu_;
  const Eigen::Map<const Vec> x_end(x + n_ * nx, nx);
  if (terminal_coupled_) {
    problem_->terminalGradient(p.t + s_.horizon, x_end, part.phix);
  } else {  // its blocks' terminal terms (they read and write only those blocks)
    part.phix.segment(x0, len).setZero();
    for (const CostTerm* c : part.terminal)
      c->addTerminalGradient(p.t + s_.horizon, x_end, part.phix);
  }
  const double* phix = part.phix.data();
  for (int k = x0; k < part.x1; ++k) {
    const int o = n_ * nx + k;
    if (p.residual) {
      fl[o] = phix[k] - l[o];
    } else {
      l[o] = s == 0.0 ? phix[k] : mulAdd(-s, fl[o], phix[k]);
    }
  }
  for (int i = n_ - 1; i >= 0; --i) {
    const double* xi = x + i * nx;
    const double* ui = u + i * nu;
    const double* ln = l + (i + 1) * nx;
    double* hu = p.fu + i * nu;
    problem_->modelVjpKernelBlocks(xi, ui, ln, hx, hu, stageCache(i), part.b0, part.b1);
    const double ti = p.t + i * dtau_;
    for (const CostTerm* c : part.local) {
      if (i == 0 && c->stateOnly()) continue;
      c->addGradientKernel(ti, xi, ui, hx, hu);
    }
    if (i == 0) break;
    if (batched) {
      const double* g = batched_gx_.data() + (i - 1) * nx;
      for (int k = x0; k < part.x1; ++k) hx[k] += g[k];
    }
    const int o = i * nx + x0;
    if (p.residual) {
      stageCombineN<0>(fl + o, ln + x0, dtau_, hx + x0, 1.0, l + o, len);
    } else {
      stageCombineN<0>(l + o, ln + x0, dtau_, hx + x0, s, fl + o, len);
    }
  }
}

// A product that returns false (the converged mode's budget: it would not fit) is not made: the
// solve stops there (*cut) and the products done give the step, never a column left over from
// the last product.
template <class Op>
SolveStatus CmscgmresSolver::gmres(Op&& op, ConstVecRef b, VecRef x, int kmax, double tolerance,
                                   GmresWorkspace& ws, int* iters, double* final_residual,
                                   bool* cut) {
  const auto product = [&](auto&& v) {
    if constexpr (std::is_same_v<decltype(op(v, ws.w)), bool>) {
      return op(v, ws.w);
    } else {
      op(v, ws.w);
      return true;
    }
  };
  kmax = std::min<int>(kmax, static_cast<int>(ws.hessenberg.cols()));
  *iters = 0;
  if (cut) *cut = false;
  const double stop = tolerance > 0.0 ? tolerance * b.norm() : 0.0;
  if (x.isZero(0.0)) {
    ws.r = b;
  } else {
    if (!product(x)) {
      if (cut) *cut = true;
      return SolveStatus::kOk;  // the warm start unchanged
    }
    ws.r = b - ws.w;
  }
  const double beta = ws.r.norm();
  *final_residual = beta;
  if (!std::isfinite(beta)) return SolveStatus::kNonFinite;
  // Already solved (e.g. started exactly at the optimum): nothing to do, and no 0/0 below.
  if (beta <= 1e-300 || beta <= stop) return SolveStatus::kOk;
  auto& V = ws.basis;
  auto& H = ws.hessenberg;
  V.col(0) = ws.r / beta;
  ws.g.setZero();
  ws.g[0] = beta;
  int k = 0;
  while (k < kmax) {
    if (!product(V.col(k))) {
      if (cut) *cut = true;
      break;
    }
    for (int j = 0; j <= k; ++j) {  // modified Gram-Schmidt
      H(j, k) = ws.w.dot(V.col(j));
      ws.w -= H(j, k) * V.col(j);
    }
    const double hnext = ws.w.norm();
    H(k + 1, k) = hnext;
    for (int j = 0; j < k; ++j) {  // previous Givens rotations
      const double a = H(j, k), c = H(j + 1, k);
      H(j, k) = ws.givens_c[j] * a + ws.givens_s[j] * c;
      H(j + 1, k) = -ws.givens_s[j] * a + ws.givens_c[j] * c;
    }
    const double denom = std::hypot(H(k, k), H(k + 1, k));
    if (!std::isfinite(denom)) return SolveStatus::kNonFinite;
    if (denom == 0.0) {  // A v_k lies in the span of the basis with zero component: singular.
      if (k == 0) return SolveStatus::kGmresBreakdown;
      break;
    }
    ws.givens_c[k] = H(k, k) / denom;
    ws.givens_s[k] = H(k + 1, k) / denom;
    H(k, k) = denom;
    H(k + 1, k) = 0.0;
    ws.g[k + 1] = -ws.givens_s[k] * ws.g[k];
    ws.g[k] = ws.givens_c[k] * ws.g[k];
    ++k;
    // Happy breakdown: the Krylov space is invariant, the least-squares solution is exact.
    if (hnext <= 1e-14 * beta) break;
    // Inexact solve: the least-squares residual |g_k| = ||b - A x_k|| is small enough.
    if (std::abs(ws.g[k]) <= stop) break;
    if (k < kmax) V.col(k) = ws.w / hnext;
  }
  // Back substitution on the rotated (upper-triangular) Hessenberg matrix.
  for (int i = k - 1; i >= 0; --i) {
    double sum = ws.g[i];
    for (int j = i + 1; j < k; ++j) sum -= H(i, j) * ws.y[j];
    ws.y[i] = sum / H(i, i);
  }
  for (int j = 0; j < k; ++j) x += ws.y[j] * V.col(j);
  *iters = k;
  *final_residual = std::abs(ws.g[k]);
  return std::isfinite(*final_residual) ? SolveStatus::kOk : SolveStatus::kNonFinite;
}

double CmscgmresSolver::singleShootingCost(double t, const Vec& x, const Vec& u) const {
  double v = 0.0;
  for (int i = 0; i < n_; ++i) {
    v += dtau_ *
         problem_->stageCost(t + i * dtau_, x.segment(i * nx_, nx_), u.segment(i * nu_, nu_));
  }
  return v + problem_->terminalCost(t + s_.horizon, x.segment(n_ * nx_, nx_));
}

SolveInfo CmscgmresSolver::initialize(double t, ConstVecRef x0) {
  checkProblemSizes("initialize");
  checkSize("initialize", "x0", x0.size(), nx_, "the problem's nx");
  const auto start = std::chrono::steady_clock::now();
  SolveInfo info;
  x0p_ = x0;
  fx_.setZero();
  fl_.setZero();
  rollout(t, x0p_, u_, 0.0, x_, lambda_, fu_);
  double norm = fu_.norm();
  int total_iters = 0;
  // Newton on Fu = 0 with a line search on ||Fu||. Fu is the gradient of the single-shooting cost
  // V(U) divided by dtau, and A = dFu/dU its (reduced) Hessian; where that line search finds no
  // decrease or only crawls (A indefinite or nearly singular: a far target, saturated inputs,
  // large costates) the rest is a minimisation of V: Newton steps on A + mu I with mu adapted
  // (Levenberg-Marquardt; from 1, the order of the inputs' own curvature 2R), accepted by an
  // Armijo test on V. mu falls to 0 near the minimum, where the full Newton step converges
  // quadratically. Where Newton's steps decrease ||Fu|| with alpha >= 1/32 nothing changes (all
  // scenarios but the starts of safe_avoidance and paper_avoidance_map).
  bool on_cost = false;
  double mu = 0.0, cost = 0.0;
  for (int it = 0; it < s_.init_max_iterations && norm > s_.init_tolerance; ++it) {
    if (!std::isfinite(norm)) break;
    // Newton step (A + mu I) dU = -Fu with A v = (Fu(U + eps v) - Fu(U)) / eps, single shooting.
    const double eps = 1e-7 * (1.0 + u_.norm());
    auto jac = [&](ConstVecRef v, VecRef out) {
      u_trial_ = u_ + eps * v;
      rollout(t, x0p_, u_trial_, 0.0, x2_, l2_, fu2_);
      out = (fu2_ - fu_) / eps;
      if (mu > 0.0) out += mu * v;
    };
    b_ = -fu_;
    w_.setZero();
    int iters = 0;
    double gres = 0.0;
    // (Solved to the end: the start of the continuation is an exact solution.)
    const SolveStatus st = gmres(jac, b_, w_, s_.init_kmax, 0.0, init_ws_, &iters, &gres);
    total_iters += iters;
    if (st != SolveStatus::kOk && !on_cost) {
      info.status = st;
      break;
    }
    if (!on_cost) {
      // Backtracking on ||Fu|| keeps Newton safe far from the solution.
      double alpha = 1.0;
      bool accepted = false;
      for (int ls = 0; ls < 30; ++ls, alpha *= 0.5) {
        u_trial_ = u_ + alpha * w_;
        rollout(t, x0p_, u_trial_, 0.0, x2_, l2_, fu2_);
        const double trial = fu2_.norm();
        if (std::isfinite(trial) && trial < (1.0 - 1e-4 * alpha) * norm) {
          accepted = true;
          break;
        }
      }
      // No decrease of ||Fu|| along Newton's step, or only by a crawl of short steps (measured:
      // paper_avoidance_map's start took 45 such steps from ||Fu|| 0.86 to 0.80): minimise V.
      if (!accepted || alpha < 1.0 / 32.0) {
        on_cost = true;
        mu = 1.0;
        cost = singleShootingCost(t, x_, u_);
        continue;
      }
      u_ = u_trial_;
    } else {
      const double slope = dtau_ * fu_.dot(w_);  // dV/dalpha at 0
      if (st != SolveStatus::kOk || !(slope < 0.0) || !w_.allFinite()) {
        if ((mu *= 4.0) > 1e12) break;
        continue;
      }
      double alpha = 1.0, trial_cost = 0.0;
      bool accepted = false;
      for (int ls = 0; ls < 30; ++ls, alpha *= 0.5) {
        u_trial_ = u_ + alpha * w_;
        rollout(t, x0p_, u_trial_, 0.0, x2_, l2_, fu2_);
        trial_cost = singleShootingCost(t, x2_, u_trial_);
        if (std::isfinite(trial_cost) && trial_cost <= cost + 1e-4 * alpha * slope) {
          accepted = true;
          break;
        }
      }
      if (!accepted) {
        if ((mu *= 4.0) > 1e12) break;
        continue;
      }
      if (alpha == 1.0) mu = mu < 1e-8 ? 0.0 : 0.25 * mu;
      u_ = u_trial_;
      cost = trial_cost;
    }
    rollout(t, x0p_, u_, 0.0, x_, lambda_, fu_);
    norm = fu_.norm();
  }
  w_.setZero();
  fx_.setZero();
  fl_.setZero();
  info.residual = norm;
  info.residual_u = norm;
  info.gmres_iterations = total_iters;
  if (!std::isfinite(norm)) {
    info.status = SolveStatus::kNonFinite;
  } else if (info.status == SolveStatus::kNotInitialized) {
    info.status = SolveStatus::kOk;
  }
  initialized_ = info.status == SolveStatus::kOk;
  info.solve_time_us =
      std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - start).count();
  last_info_ = info;
  return info;
}

SolveInfo CmscgmresSolver::update(double t, ConstVecRef x0) {
  checkProblemSizes("update");
  checkSize("update", "x0", x0.size(), nx_, "the problem's nx");
  problem_->dynamics(x0, u_.head(nu_), x0dot_);
  return update(t, x0, x0dot_);
}

// The continuation's base roll-out x1, l1, fu1 at U from x0p_. The products that follow differ
// from it by O(h): the terms that linearise are expanded about it here, and the products take
// the expansion (until batched_mode_ is set back to kExact).
void CmscgmresSolver::baseRollout(double t, double defect_scale) {
  batched_mode_ = s_.linearized_products ? BatchedMode::kLinearize : BatchedMode::kExact;
  rollout(t, x0p_, u_, defect_scale, x1_, l1_, fu1_);
  if (s_.linearized_products) batched_mode_ = BatchedMode::kLinearized;
}

SolveStatus CmscgmresSolver::continuationStep(double t, ConstVecRef x0dot, double dt, int kmax,
                                              VecRef w, int* iterations, double* gmres_residual) {
  const double h = s_.fd_step, zeta = s_.zeta;
  const double shrink = 1.0 - h * zeta;
  // Trial trajectory at t + h from x0 + h x0dot with the current U and shrunk defects.
  x0p_ = x_.head(nx_) + h * x0dot;
  struct ModeScope {  // the terms that linearise are evaluated anew again after the step
    BatchedMode& mode;
    ~ModeScope() { mode = BatchedMode::kExact; }
  } scope{batched_mode_};
  baseRollout(t + h, shrink);
  b_ = -zeta * fu_ - (fu1_ - fu_) / h;
  auto condensed = [&](ConstVecRef v, VecRef out) {
    u_trial_ = u_ + h * v;
    rollout(t + h, x0p_, u_trial_, shrink, x2_, l2_, fu2_);
    out = (fu2_ - fu1_) / h;
  };
  const SolveStatus st =
      gmres(condensed, b_, w, kmax, s_.gmres_tolerance, gmres_ws_, iterations, gmres_residual);
  if (st != SolveStatus::kOk) return st;
  // Expansion: dX/dt and dLambda/dt from the same recursions with the solved input rate.
  u_trial_ = u_ + h * w;
  rollout(t + h, x0p_, u_trial_, shrink, x2_, l2_, fu2_);
  if (!w.allFinite() || !x2_.allFinite() || !l2_.allFinite()) return SolveStatus::kNonFinite;
  u_ += dt * w;
  for (int i = 0; i < n_; ++i) problem_->projectInputs(u_.segment(i * nu_, nu_));
  const int tail = n_ * nx_;
  x_.tail(tail) += (dt / h) * (x2_.tail(tail) - x_.tail(tail));
  lambda_.tail(tail) += (dt / h) * (l2_.tail(tail) - lambda_.tail(tail));
  return SolveStatus::kOk;
}

double CmscgmresSolver::residualAtPrediction(double t, ConstVecRef x0dot) {
  stage_x0_ = x_.head(nx_);
  x_.head(nx_) += s_.sampling_period * x0dot;
  computeResiduals(t + s_.sampling_period);
  const double r = std::sqrt(fx_.squaredNorm() + fl_.squaredNorm() + fu_.squaredNorm());
  x_.head(nx_) = stage_x0_;
  return r;
}

SolveInfo CmscgmresSolver::update(double t, ConstVecRef x0, ConstVecRef x0dot) {
  checkProblemSizes("update");
  checkSize("update", "x0", x0.size(), nx_, "the problem's nx");
  checkSize("update", "x0dot", x0dot.size(), nx_, "the problem's nx");
  const auto start = std::chrono::steady_clock::now();
  if (pool_) pool_->markBurst();
  wakeThreads();
  SolveInfo info;
  auto finish = [&](SolveStatus st) {
    info.status = st;
    info.solve_time_us =
        std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - start).count();
    last_info_ = info;
    return info;
  };
  if (!initialized_) return finish(SolveStatus::kNotInitialized);
  setInitialState(x0);
  computeResiduals(t);
  info.residual_before = std::sqrt(fx_.squaredNorm() + fl_.squaredNorm() + fu_.squaredNorm());
  if (!std::isfinite(info.residual_before) || !x0dot.allFinite()) {
    return finish(SolveStatus::kNonFinite);
  }
  SolveStatus st = continuationStep(t, x0dot, s_.sampling_period, s_.kmax, w_,
                                    &info.gmres_iterations, &info.gmres_residual);
  if (st != SolveStatus::kOk) {
    w_.setZero();
    return finish(st);
  }
  // Residual of the updated solution at the time and state it was made for.
  info.residual = residualAtPrediction(t, x0dot);
  // Corrector: where the one linearised step left a large residual (an active-set change of a
  // bound, a new target), Newton steps at the predicted point, i.e. continuation steps with the
  // state held (x0dot = 0) and dt = 1 / zeta. The rate w_ stays the warm start of the next update.
  for (int c = 0; c < s_.max_correctors && info.residual > s_.corrector_threshold; ++c) {
    // A corrector is kept only if it lowers the residual (no globalisation otherwise).
    u_backup_ = u_;
    x_backup_ = x_;
    l_backup_ = lambda_;
    x_.head(nx_) += s_.sampling_period * x0dot;
    zero_nx_.setZero();
    w_corr_.setZero();
    int iters = 0;
    double gres = 0.0;
    st = continuationStep(t + s_.sampling_period, zero_nx_, 1.0 / s_.zeta, s_.corrector_kmax,
                          w_corr_, &iters, &gres);
    double corrected = std::numeric_limits<double>::infinity();
    if (st == SolveStatus::kOk) {
      computeResiduals(t + s_.sampling_period);
      corrected = std::sqrt(fx_.squaredNorm() + fl_.squaredNorm() + fu_.squaredNorm());
    }
    x_.head(nx_) = x_backup_.head(nx_);
    if (!(corrected < info.residual)) {
      u_ = u_backup_;
      x_ = x_backup_;
      lambda_ = l_backup_;
      residualAtPrediction(t, x0dot);  // restores Fx, Flambda, Fu of the kept solution
      break;
    }
    info.gmres_iterations += iters;
    info.gmres_residual = gres;
    ++info.correctors;
    info.residual = corrected;
  }
  // Converged mode: also where the continuation's plan left the box (it may by update_margin).
  if (s_.mode == SolverMode::kConverged && std::isfinite(info.residual) &&
      (info.residual > s_.tolerance || !inBox(u_))) {
    convergeWithinBudget(t, x0dot, start, &info);
  }
  info.residual_u = fu_.norm();
  if (!std::isfinite(info.residual)) return finish(SolveStatus::kNonFinite);
  if (info.residual > s_.divergence_residual) return finish(SolveStatus::kDiverged);
  // Converged mode: a plan above the tolerance, or outside the box (no iteration fitted after a
  // continuation step that left it), is not the OCP's solution.
  const bool inaccurate =
      s_.mode == SolverMode::kConverged && (info.residual > s_.tolerance || !inBox(u_));
  return finish(inaccurate ? SolveStatus::kInaccurate : SolveStatus::kOk);
}

// Converged mode (docs/design.md): the OCP at the point the update is made for, (t + dt,
// x0 + dt x0dot), with the inputs' box as hard constraints besides the dummy-input cost (whose
// C2 continuation past the floor would let a saturated optimum lie outside the box). Newton on the
// single-shooting residual Fu(U) = 0 (X and Lambda the exact roll-outs, so Fx = Flambda = 0)
// projected on the box (Bertsekas' projected Newton): an input at a bound with Fu pushing it
// outwards is held there (the bound's multiplier is -Fu), ||F|| is the norm of Fu over the others,
// and the step solves the Newton system on those, trials projected back into the box. Globalised
// as the initialisation: backtracking on ||F||, and where that finds no decrease or only crawls,
// Levenberg-Marquardt steps (A + mu I) accepted by an Armijo test on the cost V(U). The Jacobian
// products are forward differences with a step of 1e-7 (1 + |U|), near-exact, so Newton converges
// quadratically. The budget bounds every roll-out (RolloutBudget): a GMRES solve is cut where
// its next product would not fit (the products so far give the step), a line search where its
// next trial would not.
constexpr int kLanczosSteps = 12;     // the saddle test's products
constexpr int kWarmLanczosSteps = 4;  // from the last test's Ritz vector (leastFreeCurvature)

namespace {

// The converged mode's budget as a bound on its roll-outs (GMRES products, line-search trials,
// Lanczos products, each with its share of the work around it, e.g. Gram-Schmidt): take() is
// whether one more, `reserve` more after it and the update's closing one fit before the budget
// ends. The time of one is the last iteration's per roll-out; the clock is read once a quarter of
// what fitted at the last reading is used, so a single drone (0.4 us a roll-out against 20 ms)
// reads it about once an iteration, and an estimate up to 4x too low overruns by about one
// roll-out. (The estimate it replaced, a whole iteration from the last update's, missed
// iterations that grew: Eisenstat-Walker's forcing term tightens as ||F|| falls, circle20 at a 1
// ms budget went from 10 to 32 products, overruns of 5-25 %.)
template <class TimePoint>
class RolloutBudget {
 public:
  RolloutBudget(TimePoint start, double budget_us, double rollout_us)
      : start_(start), budget_us_(budget_us), rollout_us_(rollout_us) {}
  // Whether n roll-outs and the closing one fit at `now`; grants a quarter of what does.
  bool fits(TimePoint now, int n) {
    const double left =
        budget_us_ - std::chrono::duration<double, std::micro>(now - start_).count();
    // No estimate yet (the solver's first iterating update): n whenever time is left.
    const double can = rollout_us_ > 0.0 ? left / rollout_us_ - 1.0 : (left > 0.0 ? n : -1.0);
    granted_ = can >= n ? std::max<double>(n, std::floor(0.25 * can)) : 0;
    return can >= n;
  }
  bool fits(int n) { return fits(std::chrono::steady_clock::now(), n); }
  bool take(int reserve = 0) {
    if (granted_ <= reserve && !fits(1 + reserve)) return false;
    --granted_;
    return true;
  }
  void consume(int n) { granted_ -= n; }
  // After an iteration (its clock reading): its time per roll-out becomes the estimate.
  void observe(TimePoint now, double rollout_us) {
    rollout_us_ = rollout_us;
    fits(now, 0);
  }

 private:
  TimePoint start_;
  double budget_us_, rollout_us_;
  double granted_ = 0;
};

}  // namespace

template <class TimePoint>
void CmscgmresSolver::convergeWithinBudget(double t, ConstVecRef x0dot, TimePoint start,
                                           SolveInfo* info) {
  using Clock = std::chrono::steady_clock;
  const double t1 = t + s_.sampling_period;
  const auto us_since = [](TimePoint from, TimePoint to) {
    return std::chrono::duration<double, std::micro>(to - from).count();
  };
  TimePoint now = Clock::now();
  // Started where the prediction's roll-out, a GMRES product and a trial fit (the last update's
  // least time per roll-out: a single drone's is about 0.4 us, fifty drones' 100 us).
  RolloutBudget<TimePoint> budget(start, 1e6 * s_.timeBudget(), rollout_us_);
  if (!budget.fits(now, 3)) {
    // Skipped: the estimate halves so that one inflated by a preemption (a single iteration's
    // roll-out of 4 ms, more than a 1 ms budget) does not stop every update after it.
    rollout_us_ *= 0.5;
    return;
  }
  budget.consume(1);
  const TimePoint begin = now;
  // The continuation's (multiple-shooting) point is kept if Newton ends worse than it started
  // and that point is inside the box.
  const double continuation_residual = info->residual;
  const bool continuation_in_box = inBox(u_);
  u_backup_ = u_;
  x_backup_ = x_;
  l_backup_ = lambda_;
  x_measured_ = x_.head(nx_);
  x_predicted_ = x_measured_ + s_.sampling_period * x0dot;
  u_ = u_.cwiseMax(box_lo_).cwiseMin(box_hi_);
  rollout(t1, x_predicted_, u_, 0.0, x_, lambda_, fu_);
  double norm = boxResidual(u_, fu_);
  bool on_cost = false;
  double mu = 0.0, cost = 0.0;
  double most_rollouts = 0.0, least_rollout_us = std::numeric_limits<double>::infinity();
  int iterations = 0, rollouts = 0;
  // Armijo on V along the projected path: V(P(U + alpha dU)) <= V + 1e-4 dtau Fu'(P(..) - U).
  const auto cost_decrease = [&](double trial_cost) {
    return trial_cost <= cost + 1e-4 * dtau_ * fu_.dot(u_trial_ - u_);
  };
  // Newton on ||F|| converges to any stationary point of V, also a saddle (a plan straight at an
  // obstacle the target lies behind: paper_avoidance's first updates, curvature -0.57). Once
  // converged, Lanczos estimates the least curvature on the free inputs; if negative, the point
  // is left downhill along its direction and V minimised from there (Levenberg-Marquardt, which
  // only descends), once per update, only where the test, the line search and four iterations fit
  // the budget.
  // out_of_time: the budget cut an iteration (or Levenberg-Marquardt gave up); no saddle test.
  bool out_of_time = false, have_saddle = false;
  double saddle_norm = 0.0;
  for (int escapes = 0;; ++escapes) {
    while (std::isfinite(norm) && norm > s_.tolerance) {
      const TimePoint it_start = now;
      rollouts = 0;
      // The inputs held at their bounds, and the right-hand side -Fu on the others.
      for (Eigen::Index i = 0; i < u_.size(); ++i) {
        const bool held =
            (u_[i] <= box_lo_[i] && fu_[i] > 0.0) || (u_[i] >= box_hi_[i] && fu_[i] < 0.0);
        free_[i] = held ? 0.0 : 1.0;
        b_[i] = held ? 0.0 : -fu_[i];
      }
      const double eps = 1e-7 * (1.0 + u_.norm());
      bool cut = false;  // the budget stopped this iteration's GMRES or line search
      // (P A P + mu P + (I - P)) v, P the free inputs' mask: the held ones decouple (identity).
      // Only where a trial of the step still fits after it.
      auto jac = [&](ConstVecRef v, VecRef out) -> bool {
        if (!budget.take(1)) {
          cut = true;
          return false;
        }
        masked_ = free_.cwiseProduct(v);
        u_trial_ = u_ + eps * masked_;
        rollout(t1, x_predicted_, u_trial_, 0.0, x2_, l2_, fu2_);
        ++rollouts;
        out = free_.cwiseProduct((fu2_ - fu_) / eps + mu * masked_) + (v - masked_);
        return true;
      };
      int iters = 0;
      // Eisenstat-Walker's forcing term ||F|| far away; close by (||F|| < 0.01, where Newton is
      // quadratic) one that lands at a tenth of the tolerance in one step: an iteration saved
      // costs more than the few GMRES iterations more (paper_square, 1 and 20 drones).
      const double forcing =
          norm < 1e-2 ? std::max(0.1 * s_.tolerance / norm, 1e-12) : std::min(0.1, norm);
      bool gmres_cut = false;
      double gmres_residual = 0.0;
      w_corr_.setZero();
      const SolveStatus st = gmres(jac, b_, w_corr_, s_.init_kmax, forcing, init_ws_, &iters,
                                   &gmres_residual, &gmres_cut);
      info->gmres_iterations += iters;
      if (cut && iters == 0) {  // not one product fitted: no step
        out_of_time = true;
        break;
      }
      bool stop = false, accepted = false;
      double alpha = 1.0, trial_cost = 0.0, trial_norm = 0.0;
      if (!on_cost && st == SolveStatus::kOk) {
        for (int ls = 0; ls < 12; ++ls, alpha *= 0.5) {
          if (!budget.take()) {
            cut = true;
            break;
          }
          u_trial_ = (u_ + alpha * w_corr_).cwiseMax(box_lo_).cwiseMin(box_hi_);
          rollout(t1, x_predicted_, u_trial_, 0.0, x2_, l2_, fu2_);
          ++rollouts;
          trial_norm = boxResidual(u_trial_, fu2_);
          if (std::isfinite(trial_norm) && trial_norm < (1.0 - 1e-4 * alpha) * norm) {
            accepted = true;
            break;
          }
        }
        if (!cut && (!accepted || alpha < 1.0 / 32.0)) {
          // No decrease of ||F|| along Newton's step, or only a crawl: minimise V instead.
          accepted = false;
          on_cost = true;
          mu = 1.0;
          cost = singleShootingCost(t1, x_, u_);
        }
      } else {
        if (!on_cost) {  // a breakdown of Newton's system: regularise it
          on_cost = true;
          mu = 1.0;
          cost = singleShootingCost(t1, x_, u_);
        }
        if (st == SolveStatus::kOk && w_corr_.allFinite() && fu_.dot(w_corr_) < 0.0) {
          for (int ls = 0; ls < 12; ++ls, alpha *= 0.5) {
            if (!budget.take()) {
              cut = true;
              break;
            }
            u_trial_ = (u_ + alpha * w_corr_).cwiseMax(box_lo_).cwiseMin(box_hi_);
            rollout(t1, x_predicted_, u_trial_, 0.0, x2_, l2_, fu2_);
            ++rollouts;
            trial_cost = singleShootingCost(t1, x2_, u_trial_);
            if (std::isfinite(trial_cost) && cost_decrease(trial_cost)) {
              accepted = true;
              break;
            }
          }
        }
        if (accepted) {
          if (alpha == 1.0) mu = mu < 1e-8 ? 0.0 : 0.25 * mu;
          cost = trial_cost;
          trial_norm = boxResidual(u_trial_, fu2_);
        } else if (!cut) {
          mu *= 4.0;
          stop = mu > 1e12;
        }
      }
      if (accepted) {
        u_ = u_trial_;
        x_.swap(x2_);  // the accepted trial's roll-out is the new point (O(1), no copy)
        lambda_.swap(l2_);
        fu_.swap(fu2_);
        norm = trial_norm;
      }
      ++iterations;
      now = Clock::now();
      rollouts = std::max(rollouts, 1);
      most_rollouts = std::max<double>(most_rollouts, rollouts);
      const double per_rollout = us_since(it_start, now) / rollouts;
      least_rollout_us = std::min(least_rollout_us, per_rollout);
      budget.observe(now, per_rollout);
      if (stop || cut) {
        out_of_time = true;
        break;
      }
    }
    if (out_of_time || !(norm <= s_.tolerance) || escapes >= 1) break;
    // Skipped after a single full Newton step from a point tested a minimum with clear curvature
    // within the last 10 updates: the warm start then continues that minimum (a saddle is reached
    // where the minimum it followed vanishes or after a jump: more iterations, or flat curvature).
    ++updates_since_test_;
    ++updates_since_full_test_;
    if (iterations <= 1 && escapes == 0 && last_curvature_ > 0.5 && updates_since_test_ <= 10) {
      break;
    }
    updates_since_test_ = 0;
    // Within 10 updates of a full test that found a minimum (curvature above 0.5, and every test
    // since) and where this update's iterations moved U by at most 10 % from the continuation's
    // point, 4 products from the last Ritz vector instead of 12 from the fixed start. The least
    // eigenvalue of the symmetric dFu/dU moves by at most ||dA|| (Weyl), which is small where U
    // moved little, and its vector with it: where a minimum the continuation follows turns into
    // a saddle (twenty drones' symmetric pass: 2.0, 1.96, 1.39, 0.38, -0.91 on consecutive
    // updates) it is along the mode that was the least, which the Krylov space of its last vector
    // holds; a Ritz value bounds the least eigenvalue from above, so only a new direction, after
    // a jump, can be missed: paper_avoidance's 4 m target steps move U by 62 % onto a saddle of
    // curvature -0.71 that the warm test misses. Any curvature at or below 0.5, an escape, a
    // larger move: full again.
    const double moved = (u_ - u_backup_).norm();
    const bool warm =
        last_curvature_ > 0.5 && updates_since_full_test_ <= 10 && moved <= 0.1 * u_.norm();
    if (!warm) updates_since_full_test_ = 0;
    const int k = std::min<int>(static_cast<int>(init_ws_.hessenberg.cols()),
                                warm ? kWarmLanczosSteps : kLanczosSteps);
    // Started where it, the escape's 20 trials and four iterations are predicted to fit (the
    // products are not checked one by one: at most 12 of the 32 + 4 iterations predicted).
    if (!budget.fits(k + 20 + 4 * static_cast<int>(most_rollouts))) break;
    int lanczos_rollouts = 0;
    const double theta = leastFreeCurvature(t1, k, warm, curvature_dir_, &lanczos_rollouts);
    budget.consume(lanczos_rollouts);
    last_curvature_ = std::isfinite(theta) ? theta : -1.0;
    if (!(theta < -1e-5)) break;
    const double v0 = singleShootingCost(t1, x_, u_);
    double best_v = v0, best_step = 0.0;
    for (double side : {1.0, -1.0}) {  // the first halving that lowers V, the lower side kept
      for (double alpha = 1.0; alpha > 1e-3 && !out_of_time; alpha *= 0.5) {
        if (!budget.take(1)) {  // the escape's roll-out after it
          out_of_time = true;
          break;
        }
        u_trial_ = (u_ + side * alpha * curvature_dir_).cwiseMax(box_lo_).cwiseMin(box_hi_);
        rollout(t1, x_predicted_, u_trial_, 0.0, x2_, l2_, fu2_);
        const double v = singleShootingCost(t1, x2_, u_trial_);
        if (v < v0) {
          if (v < best_v) {
            best_v = v;
            best_step = side * alpha;
          }
          break;
        }
      }
    }
    if (best_step == 0.0 || out_of_time) break;
    budget.consume(1);
    if (!have_saddle) {
      u_saddle_ = u_;
      x_saddle_ = x_;
      l_saddle_ = lambda_;
      fu_saddle_ = fu_;
      saddle_norm = norm;
      have_saddle = true;
    }
    u_ = (u_ + best_step * curvature_dir_).cwiseMax(box_lo_).cwiseMin(box_hi_);
    rollout(t1, x_predicted_, u_, 0.0, x_, lambda_, fu_);
    norm = boxResidual(u_, fu_);
    on_cost = true;
    mu = 1.0;
    cost = best_v;
  }
  // A minimum not reached within the budget: the stationary point stays (it is the OCP's KKT
  // point, converged; the next update tries again).
  if (have_saddle && !(norm <= s_.tolerance)) {
    u_ = u_saddle_;
    x_ = x_saddle_;
    lambda_ = l_saddle_;
    fu_ = fu_saddle_;
    norm = saddle_norm;
  }
  rollout_us_ = std::isfinite(least_rollout_us) ? least_rollout_us : rollout_us_;
  x_.head(nx_) = x_measured_;  // X's head is the measurement, as after every update
  if (!std::isfinite(norm) || (continuation_in_box && !(norm < continuation_residual))) {
    u_ = u_backup_;
    x_ = x_backup_;
    lambda_ = l_backup_;
    residualAtPrediction(t, x0dot);  // restores Fx, Flambda, Fu of the kept solution
  } else {
    fx_.setZero();  // a single-shooting point: no defects
    fl_.setZero();
    info->residual = norm;
  }
  info->iterations = iterations;
  info->iteration_time_us = us_since(begin, Clock::now());
}

// Lanczos on P A P (A = dFu/dU by forward differences of Fu at u_, P the free inputs' mask) from
// a fixed quasi-random start (a gradient start would stay in the symmetric subspace that misses
// a symmetric saddle's descent direction), or warm from d (the last Ritz vector) with a tenth of
// that start added (d alone may be an eigenvector: a one-dimensional space), fully
// reorthogonalised; the least eigenvalue of the tridiagonal matrix by bisection on its Sturm
// sequence, its eigenvector by inverse iteration.
double CmscgmresSolver::leastFreeCurvature(double t1, int k, bool warm, VecRef d, int* rollouts) {
  for (Eigen::Index i = 0; i < u_.size(); ++i) {
    const bool held =
        (u_[i] <= box_lo_[i] && fu_[i] > 0.0) || (u_[i] >= box_hi_[i] && fu_[i] < 0.0);
    free_[i] = held ? 0.0 : 1.0;
  }
  auto& V = init_ws_.basis;
  auto& a = init_ws_.givens_c;
  auto& b = init_ws_.givens_s;
  k = std::min<int>({k, static_cast<int>(V.cols()) - 1, static_cast<int>(free_.sum())});
  if (k < 1) return std::numeric_limits<double>::infinity();
  for (Eigen::Index i = 0; i < u_.size(); ++i) {
    const double phi = 0.6180339887498949 * static_cast<double>(i + 1);
    V(i, 0) = free_[i] * (phi - std::floor(phi) - 0.5);
  }
  V.col(0).normalize();
  if (warm) {
    V.col(0) = free_.cwiseProduct(d + 0.1 * V.col(0));
    const double norm = V.col(0).norm();
    if (!(norm > 0.0) || !std::isfinite(norm)) return std::numeric_limits<double>::infinity();
    V.col(0) /= norm;
  }
  const double eps = 1e-7 * (1.0 + u_.norm());
  int m = 0;
  for (int j = 0; j < k; ++j) {
    u_trial_ = u_ + eps * V.col(j);
    rollout(t1, x_predicted_, u_trial_, 0.0, x2_, l2_, fu2_);
    ++*rollouts;
    init_ws_.w = free_.cwiseProduct(fu2_ - fu_) / eps;
    a[j] = init_ws_.w.dot(V.col(j));
    for (int i = 0; i <= j; ++i) init_ws_.w -= init_ws_.w.dot(V.col(i)) * V.col(i);
    b[j] = init_ws_.w.norm();
    m = j + 1;
    if (!std::isfinite(b[j])) return std::numeric_limits<double>::infinity();
    if (b[j] <= 1e-10 * std::abs(a[j]) || j + 1 == k) break;
    V.col(j + 1) = init_ws_.w / b[j];
  }
  // Eigenvalues below x: the negative pivots of T - x I.
  const auto below = [&](double x) {
    int count = 0;
    double q = 1.0;
    for (int i = 0; i < m; ++i) {
      q = a[i] - x - (i > 0 ? b[i - 1] * b[i - 1] / q : 0.0);
      if (q == 0.0) q = 1e-300;
      count += q < 0.0;
    }
    return count;
  };
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (int i = 0; i < m; ++i) {
    const double r = (i > 0 ? std::abs(b[i - 1]) : 0.0) + (i + 1 < m ? std::abs(b[i]) : 0.0);
    lo = std::min(lo, a[i] - r);
    hi = std::max(hi, a[i] + r);
  }
  for (int it = 0; it < 100 && hi - lo > 1e-12 * (1.0 + std::abs(lo)); ++it) {
    const double mid = 0.5 * (lo + hi);
    (below(mid) >= 1 ? hi : lo) = mid;
  }
  const double theta = hi;
  // Inverse iteration (two Thomas solves) at a shift just below theta.
  auto& c = init_ws_.g;
  auto& s = init_ws_.y;
  const double shift = theta - 1e-8 * (1.0 + std::abs(theta));
  for (int i = 0; i < m; ++i) s[i] = 1.0;
  for (int pass = 0; pass < 2; ++pass) {
    for (int i = 0; i < m; ++i) {
      const double off = i > 0 ? b[i - 1] : 0.0;
      const double den = a[i] - shift - (i > 0 ? off * c[i - 1] : 0.0);
      c[i] = i + 1 < m ? b[i] / den : 0.0;
      s[i] = (s[i] - (i > 0 ? off * s[i - 1] : 0.0)) / den;
    }
    for (int i = m - 2; i >= 0; --i) s[i] -= c[i] * s[i + 1];
    s.head(m).normalize();
  }
  d.setZero();
  for (int j = 0; j < m; ++j) d += s[j] * V.col(j);
  d = free_.cwiseProduct(d);
  d.normalize();
  return d.allFinite() ? theta : std::numeric_limits<double>::infinity();
}

bool CmscgmresSolver::inBox(const Vec& u) const {
  for (Eigen::Index i = 0; i < u.size(); ++i) {
    if (u[i] < box_lo_[i] || u[i] > box_hi_[i]) return false;
  }
  return true;
}

// ||Fu|| over the inputs not held at a bound (an input at a bound with Fu pushing it outwards has
// the bound's multiplier -Fu and no residual): the box-constrained problem's KKT residual.
double CmscgmresSolver::boxResidual(const Vec& u, const Vec& fu) const {
  double sum = 0.0;
  for (Eigen::Index i = 0; i < u.size(); ++i) {
    const bool held = (u[i] <= box_lo_[i] && fu[i] > 0.0) || (u[i] >= box_hi_[i] && fu[i] < 0.0);
    if (!held) sum += fu[i] * fu[i];
  }
  return std::sqrt(sum);
}

double CmscgmresSolver::residualNorm(double t, ConstVecRef x0) {
  setInitialState(x0);
  computeResiduals(t);
  return std::sqrt(fx_.squaredNorm() + fl_.squaredNorm() + fu_.squaredNorm());
}

void CmscgmresSolver::condensedProduct(double t, ConstVecRef x0, ConstVecRef x0dot, ConstVecRef w,
                                       VecRef out) {
  const double h = s_.fd_step, shrink = 1.0 - h * s_.zeta;
  residualNorm(t, x0);
  x0p_ = x_.head(nx_) + h * x0dot;
  baseRollout(t + h, shrink);  // as continuationStep's products
  u_trial_ = u_ + h * w;
  rollout(t + h, x0p_, u_trial_, shrink, x2_, l2_, fu2_);
  batched_mode_ = BatchedMode::kExact;
  out = (fu2_ - fu1_) / h;
}

void CmscgmresSolver::singleShootingFu(double t, ConstVecRef x0, ConstVecRef u, VecRef fu) {
  x0p_ = x0;
  rollout(t, x0p_, u, 0.0, x2_, l2_, fu);
}

}  // namespace fleetmpc
