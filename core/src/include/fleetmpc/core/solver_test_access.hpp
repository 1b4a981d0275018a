#pragma once
// Test and benchmark hooks of CmscgmresSolver: the condensed operator, single-shooting Fu, the
// residual at a point and write access to the solution. Private (fleetmpc_core_internal, never
// installed): an application warm-starts through CmscgmresSolver::setInitialGuess, whose size is
// checked, and cannot put the solver into a state its update() does not expect.
#include "fleetmpc/core/cmscgmres.hpp"

namespace fleetmpc {

struct SolverTestAccess {
  /// ||F|| of the current (t, x0, U, X, Lambda); fills the solver's residual buffers.
  static double residualNorm(CmscgmresSolver& s, double t, ConstVecRef x0) {
    return s.residualNorm(t, x0);
  }
  /// The condensed operator A(w) of a continuation step at (t, x0, x0dot).
  static void condensedProduct(CmscgmresSolver& s, double t, ConstVecRef x0, ConstVecRef x0dot,
                               ConstVecRef w, VecRef out) {
    s.condensedProduct(t, x0, x0dot, w, out);
  }
  /// Fu of a single-shooting roll-out from x0 with inputs u.
  static void singleShootingFu(CmscgmresSolver& s, double t, ConstVecRef x0, ConstVecRef u,
                               VecRef fu) {
    s.singleShootingFu(t, x0, u, fu);
  }
  /// The solution itself (perturbing it, or copying another solver's): sizes are the caller's
  /// responsibility here.
  static Vec& inputs(CmscgmresSolver& s) { return s.u_; }
  static Vec& states(CmscgmresSolver& s) { return s.x_; }
  static Vec& costates(CmscgmresSolver& s) { return s.lambda_; }
};

}  // namespace fleetmpc
