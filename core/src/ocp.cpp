#include "fleetmpc/core/ocp.hpp"

#include "fleetmpc/core/batch_math.hpp"

#include <algorithm>
#include <limits>
#include <stdexcept>
#include <string>

namespace fleetmpc {

int OptimalControlProblem::addBlock(DynamicsModelPtr model) {
  if (!model) throw std::invalid_argument("OptimalControlProblem::addBlock: null model");
  const bool yaw_trig = model->yawTrigInCache() && model->yawIndex() >= 0 && model->dataSize() >= 2;
  trig_before_.push_back(static_cast<int>(trig_x_.size()));
  if (yaw_trig) {
    trig_x_.push_back(nx_ + model->yawIndex());
    trig_cache_.push_back(data_size_);
  }
  blocks_.push_back({model, nx_, nu_, data_size_, yaw_trig});
  nx_ += model->nx();
  nu_ += model->nu();
  data_size_ += model->dataSize();
  return static_cast<int>(blocks_.size()) - 1;
}

ProblemData OptimalControlProblem::createData(int stages) const {
  return ProblemData(stages, data_size_);
}

void OptimalControlProblem::addCost(CostTermPtr cost) {
  if (!cost) throw std::invalid_argument("OptimalControlProblem::addCost: null cost term");
  if (cost->batchesStages() && !cost->stateOnly()) {
    throw std::invalid_argument("OptimalControlProblem::addCost: " + cost->name() +
                                " batches stages but is not state-only");
  }
  (cost->batchesStages() ? stage_batched_ : per_stage_).push_back(cost);
  if (!cost->batchesStages()) {
    int xb = 0, xe = 0, ub = 0, ue = 0, owner = -1;
    if (cost->footprint(&xb, &xe, &ub, &ue)) {
      for (int i = 0; i < static_cast<int>(blocks_.size()) && owner < 0; ++i) {
        const Block& b = blocks_[i];
        const bool x_in = xe <= xb || (xb >= b.x_offset && xe <= b.x_offset + b.model->nx());
        const bool u_in = ue <= ub || (ub >= b.u_offset && ue <= b.u_offset + b.model->nu());
        if (x_in && u_in) owner = i;
      }
    }
    if (owner >= 0) {
      local_.push_back(cost);
      local_block_.push_back(owner);
    } else {
      coupled_.push_back(cost);
    }
  }
  costs_.push_back(std::move(cost));
}

void OptimalControlProblem::dynamicsKernel(const double* x, const double* u, double* dx,
                                           double* cache) const {
  if (cache && trig_x_.size() >= 2) {
    dynamicsWithBatchedYawTrig(x, u, dx, cache);
    return;
  }
  for (const Block& b : blocks_) {
    b.model->fKernel(x + b.x_offset, u + b.u_offset, dx + b.x_offset,
                     cache ? cache + b.data_offset : nullptr);
  }
}

// The yaws trig_x_[k_begin, k_end): their cos and sin in vector calls into the blocks' caches.
void OptimalControlProblem::batchYawTrig(const double* x, double* cache, int k_begin,
                                         int k_end) const {
  constexpr int kChunk = 64;
  double angle[kChunk], s[kChunk], c[kChunk];
  for (int k0 = k_begin; k0 < k_end; k0 += kChunk) {
    const int n = std::min(kChunk, k_end - k0);
    for (int k = 0; k < n; ++k) angle[k] = x[trig_x_[k0 + k]];
    sinCosBatch(angle, s, c, n);
    for (int k = 0; k < n; ++k) {
      double* t = cache + trig_cache_[k0 + k];
      t[0] = c[k];
      t[1] = s[k];
    }
  }
}

// Several drones: their yaws' cos and sin for the whole stage in vector calls (four per call
// with libmvec), into each block's cache, where each model reads them. Not inlined: its stack
// arrays would make the single-drone path above pay for an aligned frame.
__attribute__((noinline)) void OptimalControlProblem::dynamicsWithBatchedYawTrig(
    const double* x, const double* u, double* dx, double* cache) const {
  batchYawTrig(x, cache, 0, static_cast<int>(trig_x_.size()));
  for (const Block& b : blocks_) {
    double* bc = cache + b.data_offset;
    if (b.yaw_trig) {
      b.model->fKernelWithYawTrig(x + b.x_offset, u + b.u_offset, dx + b.x_offset, bc);
    } else {
      b.model->fKernel(x + b.x_offset, u + b.u_offset, dx + b.x_offset, bc);
    }
  }
}

void OptimalControlProblem::dynamicsKernelBlocks(const double* x, const double* u, double* dx,
                                                 double* cache, int b0, int b1) const {
  if (b0 >= b1) return;
  if (cache && trig_x_.size() >= 2) {
    const int k_end =
        b1 < static_cast<int>(blocks_.size()) ? trig_before_[b1] : static_cast<int>(trig_x_.size());
    batchYawTrig(x, cache, trig_before_[b0], k_end);
    for (int i = b0; i < b1; ++i) {
      const Block& b = blocks_[i];
      double* bc = cache + b.data_offset;
      if (b.yaw_trig) {
        b.model->fKernelWithYawTrig(x + b.x_offset, u + b.u_offset, dx + b.x_offset, bc);
      } else {
        b.model->fKernel(x + b.x_offset, u + b.u_offset, dx + b.x_offset, bc);
      }
    }
    return;
  }
  for (int i = b0; i < b1; ++i) {
    const Block& b = blocks_[i];
    b.model->fKernel(x + b.x_offset, u + b.u_offset, dx + b.x_offset,
                     cache ? cache + b.data_offset : nullptr);
  }
}

void OptimalControlProblem::modelVjpKernelBlocks(const double* x, const double* u,
                                                 const double* lambda, double* hx, double* hu,
                                                 const double* cache, int b0, int b1) const {
  for (int i = b0; i < b1; ++i) {
    const Block& b = blocks_[i];
    b.model->vjpKernel(x + b.x_offset, u + b.u_offset, lambda + b.x_offset, hx + b.x_offset,
                       hu + b.u_offset, cache ? cache + b.data_offset : nullptr);
  }
}

int OptimalControlProblem::stageBatchedLinearizationSizePart(int count, int full_count) const {
  int size = 0;
  for (const CostTermPtr& c : stage_batched_) {
    if (c->linearizationSize(full_count) > 0) size += c->linearizationSize(count);
  }
  return size;
}

void OptimalControlProblem::stageBatchedGradientsPart(double t0, double dtau, const double* xs,
                                                      int count, int full_count, double* gxs,
                                                      double* store,
                                                      const double* expansion) const {
  // Stage by stage: glibc's memset turns a fill of several kB into rep stosb, which callgrind
  // (whose counts the README quotes) counts byte by byte.
  for (int k = 0; k < count; ++k) std::fill(gxs + k * nx_, gxs + (k + 1) * nx_, 0.0);
  for (const CostTermPtr& c : stage_batched_) {
    const bool linearizes = (store || expansion) && c->linearizationSize(full_count) > 0;
    const int size = linearizes ? c->linearizationSize(count) : 0;
    if (size > 0 && store) {
      c->linearizeOverStages(t0, dtau, xs, nx_, count, gxs, store);
      store += size;
    } else if (size > 0) {
      c->addLinearizedGradientOverStages(xs, nx_, count, expansion, gxs);
      expansion += size;
    } else {
      c->addStateGradientOverStages(t0, dtau, xs, nx_, count, gxs);
    }
  }
}

void OptimalControlProblem::hamiltonianGradientKernel(double t, const double* x, const double* u,
                                                      const double* lambda, double* hx, double* hu,
                                                      const double* cache,
                                                      StateGradient state_gradient) const {
  // The blocks tile x and u: their products write all of hx and hu, the cost terms add to them.
  for (const Block& b : blocks_) {
    b.model->vjpKernel(x + b.x_offset, u + b.u_offset, lambda + b.x_offset, hx + b.x_offset,
                       hu + b.u_offset, cache ? cache + b.data_offset : nullptr);
  }
  const bool skip_state_only = state_gradient == StateGradient::kNone;
  for (const CostTermPtr& c : per_stage_) {
    if (skip_state_only && c->stateOnly()) continue;
    c->addGradientKernel(t, x, u, hx, hu);
  }
  if (state_gradient != StateGradient::kFull) return;  // the stage-batched terms are state-only
  for (const CostTermPtr& c : stage_batched_) c->addGradientKernel(t, x, u, hx, hu);
}

void OptimalControlProblem::stageBatchedGradients(double t0, double dtau, const double* xs,
                                                  int count, double* gxs) const {
  batchedGradients(t0, dtau, xs, count, gxs, nullptr, nullptr);
}

int OptimalControlProblem::stageBatchedLinearizationSize(int count) const {
  int size = 0;
  for (const CostTermPtr& c : stage_batched_) size += c->linearizationSize(count);
  return size;
}

void OptimalControlProblem::linearizeStageBatched(double t0, double dtau, const double* xs,
                                                  int count, double* gxs, double* data) const {
  batchedGradients(t0, dtau, xs, count, gxs, data, nullptr);
}

void OptimalControlProblem::linearizedStageBatchedGradients(double t0, double dtau,
                                                            const double* xs, int count,
                                                            const double* data, double* gxs) const {
  batchedGradients(t0, dtau, xs, count, gxs, nullptr, data);
}

void OptimalControlProblem::batchedGradients(double t0, double dtau, const double* xs, int count,
                                             double* gxs, double* store,
                                             const double* expansion) const {
  stageBatchedGradientsPart(t0, dtau, xs, count, count, gxs, store, expansion);
}

namespace {
void requireStackedSize(const char* what, Eigen::Index got, int want) {
  if (got != want) {
    throw std::invalid_argument(std::string("OptimalControlProblem: ") + what + " must have " +
                                std::to_string(want) + " entries, got " + std::to_string(got));
  }
}
}  // namespace

void OptimalControlProblem::dynamics(ConstVecRef x, ConstVecRef u, VecRef dx, double* cache) const {
  requireStackedSize("x", x.size(), nx_);
  requireStackedSize("u", u.size(), nu_);
  requireStackedSize("dx", dx.size(), nx_);
  dynamicsKernel(x.data(), u.data(), dx.data(), cache);
}

void OptimalControlProblem::hamiltonianGradient(double t, ConstVecRef x, ConstVecRef u,
                                                ConstVecRef lambda, VecRef hx, VecRef hu,
                                                const double* cache, bool state_gradient) const {
  requireStackedSize("x", x.size(), nx_);
  requireStackedSize("u", u.size(), nu_);
  requireStackedSize("lambda", lambda.size(), nx_);
  requireStackedSize("hx", hx.size(), nx_);
  requireStackedSize("hu", hu.size(), nu_);
  hamiltonianGradientKernel(t, x.data(), u.data(), lambda.data(), hx.data(), hu.data(), cache,
                            state_gradient ? StateGradient::kFull : StateGradient::kNone);
}

void OptimalControlProblem::terminalGradient(double t, ConstVecRef x, VecRef phix) const {
  phix.setZero();
  for (const CostTermPtr& c : costs_) {
    if (c->hasTerminal()) c->addTerminalGradient(t, x, phix);
  }
}

void OptimalControlProblem::projectInputs(VecRef u) const {
  for (const CostTermPtr& c : costs_) c->projectInputs(u);
}

void OptimalControlProblem::inputBox(VecRef lo, VecRef hi) const {
  requireStackedSize("lo", lo.size(), nu_);
  requireStackedSize("hi", hi.size(), nu_);
  lo.setConstant(-std::numeric_limits<double>::infinity());
  hi.setConstant(std::numeric_limits<double>::infinity());
  for (const CostTermPtr& c : costs_) c->narrowInputBox(lo, hi);
}

double OptimalControlProblem::stageCost(double t, ConstVecRef x, ConstVecRef u) const {
  double v = 0.0;
  for (const CostTermPtr& c : costs_) v += c->value(t, x, u);
  return v;
}

double OptimalControlProblem::terminalCost(double t, ConstVecRef x) const {
  double v = 0.0;
  for (const CostTermPtr& c : costs_) {
    if (c->hasTerminal()) v += c->terminalValue(t, x);
  }
  return v;
}

void OptimalControlProblem::dynamicsJacobians(ConstVecRef x, ConstVecRef u, MatRef fx,
                                              MatRef fu) const {
  fx.setZero();
  fu.setZero();
  for (const Block& b : blocks_) {
    const int nx = b.model->nx(), nu = b.model->nu();
    b.model->jacobians(x.segment(b.x_offset, nx), u.segment(b.u_offset, nu),
                       fx.block(b.x_offset, b.x_offset, nx, nx),
                       fu.block(b.x_offset, b.u_offset, nx, nu));
  }
}

}  // namespace fleetmpc
