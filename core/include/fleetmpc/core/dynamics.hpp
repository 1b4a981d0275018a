#pragma once
#include <memory>
#include <string>

#include "fleetmpc/core/types.hpp"

namespace fleetmpc {

/// Continuous-time dynamics x' = f(x, u) of one block of the stacked state (a drone, an obstacle).
/// A model is const during solves; it holds only parameters and sizes.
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

  /// dx = f(x, u). Sizes: x nx, u nu, dx nx.
  virtual void f(ConstVecRef x, ConstVecRef u, VecRef dx) const = 0;
  /// hx += f_x(x, u)' lambda and hu += f_u(x, u)' lambda (vector-Jacobian products for the costate).
  virtual void addVjp(ConstVecRef x, ConstVecRef u, ConstVecRef lambda, VecRef hx,
                      VecRef hu) const = 0;
  /// Per-stage scratch (doubles) that f() leaves for addVjp() at the same (x, u), e.g. cos/sin of
  /// the yaw, so that a roll-out's backward pass does not recompute them. The solver owns it.
  virtual int cacheSize() const { return 0; }
  /// f() that also fills `cache` (cacheSize() doubles); default: plain f().
  virtual void fCached(ConstVecRef x, ConstVecRef u, VecRef dx, double* /*cache*/) const {
    f(x, u, dx);
  }
  /// addVjp() reading what fCached() left at the same (x, u); default: plain addVjp().
  virtual void addVjpCached(ConstVecRef x, ConstVecRef u, ConstVecRef lambda, VecRef hx, VecRef hu,
                            const double* /*cache*/) const {
    addVjp(x, u, lambda, hx, hu);
  }
  /// Dense Jacobians fx (nx x nx) and fu (nx x nu); for tests, the reference solve and tools.
  virtual void jacobians(ConstVecRef x, ConstVecRef u, MatRef fx, MatRef fu) const = 0;
};

using DynamicsModelPtr = std::shared_ptr<const DynamicsModel>;

}  // namespace fleetmpc
