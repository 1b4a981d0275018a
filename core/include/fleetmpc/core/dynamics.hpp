#pragma once
#include <memory>
#include <string>
#include <vector>

#include "fleetmpc/core/types.hpp"

namespace fleetmpc {

/// Continuous-time dynamics x' = f(x, u) of one block of the stacked state (a drone, an obstacle).
///
/// Model and data (Crocoddyl's split): a model holds parameters and sizes only and is const
/// during solves (one model may serve many blocks, solvers and threads). What one evaluation at a
/// stage leaves for the next evaluation at that stage (cos and sin of the yaw, from f for the
/// costate's vjp) is that stage's data: dataSize() doubles that createData() makes and whoever
/// evaluates owns; the solver's workspace holds one per stage and block
/// (OptimalControlProblem::createData). The kernels take it as a raw pointer so that a
/// stage's evaluation costs no indirection.
///
/// The solver calls the two kernels, on raw pointers into one stage of the stacked vectors: a
/// roll-out calls them N times per GMRES product, and building an Eigen::Ref per argument cost
/// more than the drone model itself. f() and vjp() are size-checked wrappers for tests and
/// tools.
class DynamicsModel {
 public:
  virtual ~DynamicsModel() = default;
  virtual std::string name() const = 0;
  virtual int nx() const = 0;
  virtual int nu() const = 0;
  /// Index of the position (x, y, z) inside the block's state, or -1 if the block has none.
  virtual int positionIndex() const { return -1; }
  /// Index of the yaw angle inside the block (its tracking error is wrapped), or -1.
  virtual int yawIndex() const { return -1; }

  /// Doubles of per-stage data that fKernel() leaves for vjpKernel() at the same (x, u), e.g.
  /// cos/sin of the yaw, so that a roll-out's backward pass does not recompute them.
  virtual int dataSize() const { return 0; }
  /// One stage's data, dataSize() doubles (for callers of the kernels outside a solver).
  std::vector<double> createData() const { return std::vector<double>(dataSize(), 0.0); }
  /// dx = f(x, u): x and dx nx doubles, u nu doubles. `cache`: the stage's data to fill
  /// (dataSize() doubles), or null.
  virtual void fKernel(const double* x, const double* u, double* dx, double* cache) const = 0;
  /// True if the model's data starts with cos and sin of its yaw (x[yawIndex()]) and
  /// fKernelWithYawTrig() reads them from there: a problem with several such blocks then
  /// computes the trigonometry of a whole stage at once (sinCosBatch).
  virtual bool yawTrigInCache() const { return false; }
  /// fKernel() with cache[0] = cos(yaw), cache[1] = sin(yaw) already filled (yawTrigInCache()).
  virtual void fKernelWithYawTrig(const double* x, const double* u, double* dx,
                                  double* cache) const {
    fKernel(x, u, dx, cache);
  }
  /// hx = f_x(x, u)' lambda and hu = f_u(x, u)' lambda (vector-Jacobian products for the
  /// costate): every entry of the block's hx and hu is written, so that the Hamiltonian's
  /// gradient starts from them and the cost terms add to it (no zero fill per stage).
  /// `cache`: the data fKernel() left at the same (x, u), or null (recompute).
  virtual void vjpKernel(const double* x, const double* u, const double* lambda, double* hx,
                         double* hu, const double* cache) const = 0;
  /// Dense Jacobians fx (nx x nx) and fu (nx x nu); for tests, the reference solve and tools.
  virtual void jacobians(ConstVecRef x, ConstVecRef u, MatRef fx, MatRef fu) const = 0;

  /// dx = f(x, u); throws std::invalid_argument on wrong sizes.
  void f(ConstVecRef x, ConstVecRef u, VecRef dx) const;
  /// hx = f_x' lambda, hu = f_u' lambda; throws std::invalid_argument on wrong sizes.
  void vjp(ConstVecRef x, ConstVecRef u, ConstVecRef lambda, VecRef hx, VecRef hu) const;
};

using DynamicsModelPtr = std::shared_ptr<const DynamicsModel>;

}  // namespace fleetmpc
