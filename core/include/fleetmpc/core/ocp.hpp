#pragma once
#include <vector>

#include "fleetmpc/core/cost_terms.hpp"
#include "fleetmpc/core/dynamics.hpp"

namespace fleetmpc {

/// Evaluation data of a problem's models for every stage of a horizon (DynamicsModel, model and
/// data): stage i's dataSize() doubles at stage(i), block b's at b.data_offset within them. Made
/// by OptimalControlProblem::createData, owned by the solver's workspace; sized once.
class ProblemData {
 public:
  ProblemData() = default;
  ProblemData(int stages, int stride)
      : stride_(stride), values_(static_cast<std::size_t>(stages) * stride, 0.0) {}
  /// Stage i's data, or null when the models keep none.
  double* stage(int i) { return values_.empty() ? nullptr : values_.data() + i * stride_; }
  int stride() const { return stride_; }
  std::size_t size() const { return values_.size(); }

 private:
  int stride_ = 0;
  std::vector<double> values_;
};

/// The optimal control problem of paper eq. (4)-(8) on a stacked state: dynamics blocks (drones,
/// obstacles carried as states) placed one after the other in x and u, and a sum of cost terms.
/// The solver sees only the Hamiltonian H = L + lambda' f and its derivatives; it knows nothing of
/// what the blocks are.
class OptimalControlProblem {
 public:
  struct Block {
    DynamicsModelPtr model;
    int x_offset;
    int u_offset;
    int data_offset;  ///< into a stage's data (DynamicsModel::dataSize)
    bool yaw_trig;    ///< DynamicsModel::yawTrigInCache()
  };

  /// Appends a block; returns its index. Its offsets are the current nx(), nu().
  int addBlock(DynamicsModelPtr model);
  void addCost(CostTermPtr cost);

  int nx() const { return nx_; }
  int nu() const { return nu_; }
  const std::vector<Block>& blocks() const { return blocks_; }
  const std::vector<CostTermPtr>& costs() const { return costs_; }

  /// Doubles of model data per stage (sum over blocks).
  int dataSize() const { return data_size_; }
  /// The per-stage data of every block for `stages` stages (the model/data split: the problem
  /// and its models stay const, the solver's workspace owns this).
  ProblemData createData(int stages) const;
  /// dx = f(x, u) for the stacked state. With `cache` (a stage's data) the models leave what
  /// hamiltonianGradient() at the same (x, u) can reuse.
  void dynamics(ConstVecRef x, ConstVecRef u, VecRef dx, double* cache = nullptr) const;
  /// hx = H_x, hu = H_u at (t, x, u, lambda): cost gradients plus f_x' lambda, f_u' lambda.
  /// `cache`: filled by dynamics() at the same (x, u), or null. With state_gradient false only hu
  /// is exact: state-only terms are skipped and hx is partial (stage 0, see CostTerm::stateOnly).
  void hamiltonianGradient(double t, ConstVecRef x, ConstVecRef u, ConstVecRef lambda, VecRef hx,
                           VecRef hu, const double* cache = nullptr,
                           bool state_gradient = true) const;
  /// The two above on raw pointers to one stage's stacked vectors (x, lambda, dx, hx: nx();
  /// u, hu: nu()): the solver's roll-outs call these per stage and GMRES product.
  void dynamicsKernel(const double* x, const double* u, double* dx, double* cache) const;
  /// Which terms of H_x the kernel evaluates: all, all but the stage-batched ones (whose share the
  /// caller adds from stageBatchedGradients()), or none of the state-only terms (stage 0: only
  /// H_u is exact).
  enum class StateGradient { kFull, kExceptStageBatched, kNone };
  void hamiltonianGradientKernel(double t, const double* x, const double* u, const double* lambda,
                                 double* hx, double* hu, const double* cache,
                                 StateGradient state_gradient) const;
  /// dynamicsKernel() and the models' part of hamiltonianGradientKernel() (hx = f_x' lambda,
  /// hu = f_u' lambda) for blocks [b0, b1) only: the solver's threads each take a range of
  /// blocks. The same arithmetic per block as the whole-stage kernels (the yaws' trigonometry
  /// batched over the range where the whole stage batches it: sinCosBatch's value does not depend
  /// on its lane).
  void dynamicsKernelBlocks(const double* x, const double* u, double* dx, double* cache, int b0,
                            int b1) const;
  void modelVjpKernelBlocks(const double* x, const double* u, const double* lambda, double* hx,
                            double* hu, const double* cache, int b0, int b1) const;
  /// The terms evaluated per stage, split into those inside one block (CostTerm::footprint;
  /// localCostBlocks() the block of each) and the others (coupled); the terms that batch stages.
  const std::vector<CostTermPtr>& localCosts() const { return local_; }
  const std::vector<int>& localCostBlocks() const { return local_block_; }
  const std::vector<CostTermPtr>& coupledCosts() const { return coupled_; }
  const std::vector<CostTermPtr>& stageBatchedCosts() const { return stage_batched_; }
  /// stageBatchedGradients (mode: store null, expansion null), linearizeStageBatched (store) or
  /// linearizedStageBatchedGradients (expansion) on `count` of the horizon's `full_count` stages:
  /// a term linearises where it does over the full count, its data for these stages taking
  /// stageBatchedLinearizationSizePart(count, full_count) doubles.
  void stageBatchedGradientsPart(double t0, double dtau, const double* xs, int count,
                                 int full_count, double* gxs, double* store,
                                 const double* expansion) const;
  int stageBatchedLinearizationSizePart(int count, int full_count) const;
  /// Whether some term evaluates the horizon's stages at once (CostTerm::batchesStages).
  bool hasStageBatchedTerms() const { return !stage_batched_.empty(); }
  /// gxs[k * nx() ..] = the state gradients of the stage-batched terms at the stages
  /// x_k = xs + k * nx() (times t0 + k * dtau), k in [0, count): overwritten, not added.
  void stageBatchedGradients(double t0, double dtau, const double* xs, int count,
                             double* gxs) const;
  /// Doubles of expansion data of the stage-batched terms that linearise (CostTerm::
  /// linearizationSize) over `count` stages.
  int stageBatchedLinearizationSize(int count) const;
  /// stageBatchedGradients, storing the linearising terms' expansions into `data`.
  void linearizeStageBatched(double t0, double dtau, const double* xs, int count, double* gxs,
                             double* data) const;
  /// stageBatchedGradients with the linearising terms' expansions from the last
  /// linearizeStageBatched (the others evaluated anew).
  void linearizedStageBatchedGradients(double t0, double dtau, const double* xs, int count,
                                       const double* data, double* gxs) const;
  /// phix = phi_x(x), the terminal cost gradient.
  void terminalGradient(double t, ConstVecRef x, VecRef phix) const;
  /// Applies every term's projectInputs() to one stage's inputs.
  void projectInputs(VecRef u) const;
  /// One stage's hard input box: +-inf, narrowed by every term's narrowInputBox().
  void inputBox(VecRef lo, VecRef hi) const;
  double stageCost(double t, ConstVecRef x, ConstVecRef u) const;
  double terminalCost(double t, ConstVecRef x) const;
  /// Dense stacked Jacobians (tests and the reference solve only; allocates nothing if sized).
  void dynamicsJacobians(ConstVecRef x, ConstVecRef u, MatRef fx, MatRef fu) const;

 private:
  void dynamicsWithBatchedYawTrig(const double* x, const double* u, double* dx,
                                  double* cache) const;
  void batchYawTrig(const double* x, double* cache, int k_begin, int k_end) const;
  /// The stage-batched gradients, zeroed first: the linearising terms store their expansion
  /// into `store`, or take the one in `expansion`, or (both null) are evaluated as the rest.
  void batchedGradients(double t0, double dtau, const double* xs, int count, double* gxs,
                        double* store, const double* expansion) const;
  std::vector<Block> blocks_;
  std::vector<CostTermPtr> costs_;
  /// costs_ split: evaluated per stage / over the stages at once (batchesStages()).
  std::vector<CostTermPtr> per_stage_, stage_batched_;
  /// per_stage_ split by CostTerm::footprint: inside one block (local_, that block in
  /// local_block_) or not (coupled_), for a solver's threads.
  std::vector<CostTermPtr> local_, coupled_;
  std::vector<int> local_block_;
  int nx_ = 0;
  int nu_ = 0;
  int data_size_ = 0;
  /// Blocks whose yaw trigonometry the problem computes for them when a stage has several:
  /// the yaw's index in the stacked x and where its (cos, sin) go in a stage's cache.
  std::vector<int> trig_x_, trig_cache_;
  std::vector<int> trig_before_;  ///< per block: the trig blocks before it (into trig_x_)
};

}  // namespace fleetmpc
