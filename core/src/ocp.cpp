#include "fleetmpc/core/ocp.hpp"

#include <stdexcept>

namespace fleetmpc {

int OptimalControlProblem::addBlock(DynamicsModelPtr model) {
  if (!model) throw std::invalid_argument("OptimalControlProblem::addBlock: null model");
  blocks_.push_back({model, nx_, nu_, cache_size_});
  nx_ += model->nx();
  nu_ += model->nu();
  cache_size_ += model->cacheSize();
  return static_cast<int>(blocks_.size()) - 1;
}

void OptimalControlProblem::addCost(CostTermPtr cost) {
  if (!cost) throw std::invalid_argument("OptimalControlProblem::addCost: null cost term");
  costs_.push_back(std::move(cost));
}

void OptimalControlProblem::dynamics(ConstVecRef x, ConstVecRef u, VecRef dx, double* cache) const {
  for (const Block& b : blocks_) {
    const int nx = b.model->nx(), nu = b.model->nu();
    if (cache) {
      b.model->fCached(x.segment(b.x_offset, nx), u.segment(b.u_offset, nu),
                       dx.segment(b.x_offset, nx), cache + b.cache_offset);
    } else {
      b.model->f(x.segment(b.x_offset, nx), u.segment(b.u_offset, nu), dx.segment(b.x_offset, nx));
    }
  }
}

void OptimalControlProblem::hamiltonianGradient(double t, ConstVecRef x, ConstVecRef u,
                                                ConstVecRef lambda, VecRef hx, VecRef hu,
                                                const double* cache, bool state_gradient) const {
  hx.setZero();
  hu.setZero();
  for (const CostTermPtr& c : costs_) {
    if (!state_gradient && c->stateOnly()) continue;
    c->addGradient(t, x, u, hx, hu);
  }
  for (const Block& b : blocks_) {
    const int nx = b.model->nx(), nu = b.model->nu();
    if (cache) {
      b.model->addVjpCached(x.segment(b.x_offset, nx), u.segment(b.u_offset, nu),
                            lambda.segment(b.x_offset, nx), hx.segment(b.x_offset, nx),
                            hu.segment(b.u_offset, nu), cache + b.cache_offset);
    } else {
      b.model->addVjp(x.segment(b.x_offset, nx), u.segment(b.u_offset, nu),
                      lambda.segment(b.x_offset, nx), hx.segment(b.x_offset, nx),
                      hu.segment(b.u_offset, nu));
    }
  }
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
