#pragma once
#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "fleetmpc/core/types.hpp"

namespace fleetmpc {

/// One additive term of the stage cost L(t, x, u) and, optionally, of the terminal cost phi(x).
/// x and u are the full stacked vectors of the problem; a term knows the offsets it reads.
/// Gradients are *added* into gx, gu so that terms compose by summation. Terms are const during a
/// solve; parameters (targets, obstacle positions) change between updates through setters.
class CostTerm {
 public:
  virtual ~CostTerm() = default;
  virtual std::string name() const = 0;
  virtual double value(double t, ConstVecRef x, ConstVecRef u) const = 0;
  /// Solver kernel: gx += L_x, gu += L_u, on raw pointers to one stage's stacked x, u and the
  /// gradient buffers (the solver calls it per stage and GMRES product; no Eigen::Ref per call).
  virtual void addGradientKernel(double t, const double* x, const double* u, double* gx,
                                 double* gu) const = 0;
  /// Throws std::invalid_argument naming the term if it would read or write outside a stage of
  /// nx states and nu inputs. The kernels take raw pointers, so the solver checks every term once,
  /// when it is built for a problem.
  virtual void checkSizes(int nx, int nu) const = 0;
  /// addGradientKernel() on stacked vectors (tests, tools).
  void addGradient(double t, ConstVecRef x, ConstVecRef u, VecRef gx, VecRef gu) const {
    addGradientKernel(t, x.data(), u.data(), gx.data(), gu.data());
  }
  virtual bool hasTerminal() const { return false; }
  virtual double terminalValue(double /*t*/, ConstVecRef /*x*/) const { return 0.0; }
  virtual void addTerminalGradient(double /*t*/, ConstVecRef /*x*/, VecRef /*gx*/) const {}
  /// True when the term depends on the state only (gu untouched): the solver then skips it where
  /// only H_u is needed (stage 0, whose state is the measurement and whose H_x is never used).
  virtual bool stateOnly() const { return false; }
  /// True for a state-only term that is cheaper evaluated over all stages of the horizon at once
  /// (MapAvoidanceCost: four points per field query and vector exp). The solver then asks for its
  /// gradients once per roll-out, between the forward and the backward pass, through
  /// addStateGradientOverStages, and not per stage.
  virtual bool batchesStages() const { return false; }
  /// gx_k += L_x(x_k) for the stages x_k = xs + k * stride, gx_k = gxs + k * stride, at times
  /// t0 + k * dtau, k in [0, count). Default: addGradientKernel stage by stage (u and gu unused).
  virtual void addStateGradientOverStages(double t0, double dtau, const double* xs, int stride,
                                          int count, double* gxs) const;
  /// A stage-batched term may let the continuation's directional products (docs/design.md:
  /// (F(U + h V) - F(U)) / h, a roll-out each) take its gradient's first-order expansion about
  /// the roll-out of U instead of evaluating it anew: g(x) = g(x1) + H(x1) (x - x1), exact to
  /// O(|x - x1|^2) = O(h^2) where the forward difference itself is O(h). Doubles of the
  /// expansion's data for `count` stages; 0 (default): always evaluated anew.
  virtual int linearizationSize(int /*count*/) const { return 0; }
  /// addStateGradientOverStages at xs, and into `data` (linearizationSize doubles) the expansion
  /// about xs. Only called when linearizationSize(count) > 0.
  virtual void linearizeOverStages(double t0, double dtau, const double* xs, int stride, int count,
                                   double* gxs, double* data) const;
  /// gx_k += the expansion stored by the last linearizeOverStages, at the stages xs.
  virtual void addLinearizedGradientOverStages(const double* xs, int stride, int count,
                                               const double* data, double* gxs) const;
  /// Projects one stage's inputs back into the region where the term is well-conditioned (a
  /// safeguard applied by the solver after each update). Default: nothing.
  virtual void projectInputs(VecRef /*u*/) const {}
  /// Narrows one stage's input box [lo, hi] (stacked, nu entries each) to the hard bounds the term
  /// stands for (the converged mode keeps its plans inside them). Default: none.
  virtual void narrowInputBox(VecRef /*lo*/, VecRef /*hi*/) const {}
  /// The parts of a stage's stacked x and u the gradient kernel reads and writes, [x_begin,
  /// x_end) and [u_begin, u_end) (an empty range where it touches none), or false where unknown
  /// or scattered (default). With solver.threads > 1 a term inside one dynamics block is
  /// evaluated by the thread owning that block in the costate pass, in the serial pass's order;
  /// with any other per-stage term the costate pass runs on one thread.
  virtual bool footprint(int* /*x_begin*/, int* /*x_end*/, int* /*u_begin*/, int* /*u_end*/) const {
    return false;
  }
  /// False for a term whose kernels keep scratch between calls (PairRotationBiasCost): the
  /// solver's threads then never evaluate it concurrently.
  virtual bool reentrant() const { return true; }
};

using CostTermPtr = std::shared_ptr<CostTerm>;

/// For checkSizes(): throws unless [offset, offset + count) lies inside a vector of `size` entries
/// (`vector` is "x" or "u"), naming the term and the range.
void requireWithinStage(const CostTerm& term, const char* vector, int offset, int count, int size);

/// Quadratic tracking of one block, paper eq. (4): (x - x*)' Q (x - x*) + (u - u*)' R (u - u*),
/// with terminal cost (x_N - x*)' Qf (x_N - x*). Q, R, Qf diagonal. The yaw error (state index
/// yaw_index, -1 for none) is wrapped to (-pi, pi] so that a turn always goes the short way.
class QuadraticTrackingCost final : public CostTerm {
 public:
  /// x_offset/u_offset: where the block starts in the stacked state and input.
  QuadraticTrackingCost(int x_offset, int u_offset, const Vec& q, const Vec& r, const Vec& qf,
                        int yaw_index);
  std::string name() const override { return "QuadraticTrackingCost"; }
  void checkSizes(int nx, int nu) const override;
  void setTarget(ConstVecRef x_ref);
  const Vec& target() const { return x_ref_; }
  void setInputReference(ConstVecRef u_ref);
  double value(double t, ConstVecRef x, ConstVecRef u) const override;
  void addGradientKernel(double t, const double* x, const double* u, double* gx,
                         double* gu) const override;
  bool hasTerminal() const override { return true; }
  double terminalValue(double t, ConstVecRef x) const override;
  void addTerminalGradient(double t, ConstVecRef x, VecRef gx) const override;
  bool footprint(int* x_begin, int* x_end, int* u_begin, int* u_end) const override;

 private:
  int x_offset_, u_offset_, yaw_index_;
  Vec q_, r_, qf_, x_ref_, u_ref_;
  Vec two_q_, two_r_;  ///< 2 Q, 2 R: the gradient's factors (exact: a factor 2 does not round)
};

/// Settings of the input bounds (paper eq. 6 with the dummy-input method of docs/design.md).
struct InputBoundSettings {
  double r_slack = 0.001;  ///< weight of -v in the stage cost (paper: 0.001), (0, 1e3]
  /// The dummy input v = sqrt(rho^2 - (u - ubar)^2) is kept at or above dummy_floor * rho, where
  /// rho is the half-width of the box. Below it the eliminated cost continues as its second-order
  /// Taylor expansion, so value, gradient and curvature stay finite for every u. In (0, 1).
  double dummy_floor = 0.03;
  /// After each solver update the inputs are projected into [umin - m, umax + m] with
  /// m = update_margin * rho: a Newton step from the flat interior of the barrier cannot land deep
  /// in the stiff continuation, where the next step would overshoot back. [0, 1].
  double update_margin = 0.05;
  void validate() const;
};

/// Box bounds umin <= u <= umax on some inputs, by the paper's dummy-input method with the dummy v
/// and multiplier mu eliminated per stage in closed form: C = (u - ubar)^2 + v^2 - rho^2 = 0 and
/// dH/dv = -r + 2 mu v = 0 give v(u) and mu(u) = r / (2 v), so the stage cost gains -r v(u) and
/// H_u gains 2 mu (u - ubar) = r (u - ubar) / v. Exactly the paper's optimality conditions wherever
/// v >= dummy_floor * rho; beyond, a C2 quadratic continuation replaces the singular square root.
class InputBoundCost final : public CostTerm {
 public:
  InputBoundCost(int u_offset, const Vec& umin, const Vec& umax, const InputBoundSettings& s = {});
  std::string name() const override { return "InputBoundCost"; }
  void checkSizes(int nx, int nu) const override;
  double value(double t, ConstVecRef x, ConstVecRef u) const override;
  void addGradientKernel(double t, const double* x, const double* u, double* gx,
                         double* gu) const override;
  void projectInputs(VecRef u) const override;
  void narrowInputBox(VecRef lo, VecRef hi) const override;
  bool footprint(int* x_begin, int* x_end, int* u_begin, int* u_end) const override;
  /// The eliminated dummy input v(u_i) and multiplier mu(u_i) for input i (for reports and tests).
  double dummy(int i, double u) const;
  double multiplier(int i, double u) const;

 private:
  /// One bounded input's constants, computed once: centre ubar, half-width rho, and the switch
  /// to the quadratic continuation at |u - ubar| = e_switch (dummy v_switch, slope g1, curvature
  /// g2).
  struct Bound {
    double center, rho, rho2, e_switch, v_switch, g1, g2;
  };
  /// The same constants per field for the drone's four inputs: the gradient kernel runs on all
  /// four lanes at once, both branches computed and one selected (no per-input branch).
  struct Lanes4 {
    double center[4], rho2[4], e_switch[4], g1[4], g2[4];
  };
  void valueAndSlope(int i, double u, double* value, double* slope) const;
  int u_offset_;
  std::vector<Bound> bounds_;
  Lanes4 lanes_{};
  InputBoundSettings s_;
};

/// Parameters of the sigmoid keep-out cost, paper eq. (13): b / (1 + exp(-a (d^2 - |o - p|^2))).
struct SigmoidParams {
  double a = 6.0;  ///< sharpness [1/m^2], (0, 1e3]
  double b = 3.0;  ///< height (cost units), (0, 1e4]
  double d = 1.0;  ///< keep-out distance d_des [m], (0, 50]
  void validate() const;
};

/// The logistic factor of eq. (13) at squared distance r2, sigma = 1 / (1 + exp(-a (d^2 - r2))),
/// and 1 - sigma, both without overflow on either side (far away or deep inside). One exponential:
/// terms that need the same sigma at several heights share it.
inline void logisticOfSquaredDistance(double a, double d, double r2, double* sigma,
                                      double* one_minus) {
  const double s = a * (d * d - r2);
  const double z = std::exp(-std::abs(s));
  const double inv = 1.0 / (1.0 + z);
  *sigma = s >= 0.0 ? inv : z * inv;
  *one_minus = s >= 0.0 ? z * inv : inv;
}

/// Value of the sigmoid of eq. (13) at squared distance r2, and its derivative with respect to r2.
/// Inline: it sits in the innermost loop of every avoidance term.
inline void sigmoidOfSquaredDistance(const SigmoidParams& p, double r2, double* value,
                                     double* d_dr2) {
  double sigma, one_minus;
  logisticOfSquaredDistance(p.a, p.d, r2, &sigma, &one_minus);
  *value = p.b * sigma;
  *d_dr2 = -p.a * p.b * sigma * one_minus;
}

/// Distance beyond which the sigmoid of eq. (13) and its gradient with respect to the position are
/// both below rel * b (rel in (0, 1)): pair pruning skips pairs farther apart (docs/design.md)
/// and a map's distance field must be exact at least this far.
double sigmoidCutoffDistance(const SigmoidParams& p, double rel = 1e-12);

/// Sigmoid collision avoidance between a point p of the state (a drone's position) and an obstacle
/// o that is either another part of the state (a drone, or a moving obstacle carried as states,
/// paper section IV-A) or a fixed point. Paper eq. (13).
class SigmoidAvoidanceCost final : public CostTerm {
 public:
  /// p = x[p_offset .. +3), o = x[o_offset .. +3).
  static std::shared_ptr<SigmoidAvoidanceCost> betweenStates(int p_offset, int o_offset,
                                                             const SigmoidParams& params);
  /// p = x[p_offset .. +3), o fixed.
  static std::shared_ptr<SigmoidAvoidanceCost> toPoint(int p_offset, const Vec3& o,
                                                       const SigmoidParams& params);
  std::string name() const override { return "SigmoidAvoidanceCost"; }
  void checkSizes(int nx, int nu) const override;
  bool stateOnly() const override { return true; }
  double value(double t, ConstVecRef x, ConstVecRef u) const override;
  void addGradientKernel(double t, const double* x, const double* u, double* gx,
                         double* gu) const override;
  const SigmoidParams& params() const { return params_; }
  /// Its point (and the obstacle's state, when it is one): a drone and a moving obstacle are two
  /// blocks, and the term is then none's alone.
  bool footprint(int* x_begin, int* x_end, int* u_begin, int* u_end) const override;

  SigmoidAvoidanceCost(int p_offset, int o_offset, const Vec3& o, const SigmoidParams& params);

 private:
  /// p - o at the stacked state x.
  Vec3 difference(const double* x) const;
  int p_offset_, o_offset_;
  Vec3 o_fixed_;
  SigmoidParams params_;
};

/// Keeps one position of the stacked state, p = x[p_offset .. +3), inside the box [lo, hi] (an
/// arena already shrunk by its margin). Zero inside; outside, per axis, w f(v) of the violation v
/// (lo - p below, p - hi above) with f(v) = v^3 / (3 k) up to the knee v = k and
/// v^2 - k v + k^2 / 3 beyond: C2 (value, slope w k and curvature 2 w continue at the knee, all
/// zero at the wall), quadratic far out. State-only; inside it costs six compares. The same
/// penalty is the terminal cost: the plan's last state, which no stage cost sees, stays inside too.
class BoxWallCost final : public CostTerm {
 public:
  /// lo <= hi per axis, finite; weight w > 0 and knee k > 0 [m], finite.
  BoxWallCost(int p_offset, const Vec3& lo, const Vec3& hi, double weight, double knee = 0.1);
  std::string name() const override { return "BoxWallCost"; }
  void checkSizes(int nx, int nu) const override;
  bool stateOnly() const override { return true; }
  double value(double t, ConstVecRef x, ConstVecRef u) const override;
  void addGradientKernel(double t, const double* x, const double* u, double* gx,
                         double* gu) const override;
  bool hasTerminal() const override { return true; }
  double terminalValue(double t, ConstVecRef x) const override { return value(t, x, Vec()); }
  void addTerminalGradient(double t, ConstVecRef x, VecRef gx) const override {
    addGradientKernel(t, x.data(), nullptr, gx.data(), nullptr);
  }
  bool footprint(int* x_begin, int* x_end, int* u_begin, int* u_end) const override;
  const Vec3& lower() const { return lo_; }
  const Vec3& upper() const { return hi_; }
  double weight() const { return w_; }

 private:
  int p_offset_;
  Vec3 lo_, hi_;
  double w_, k_, w_over_k_;  ///< w / k: the cubic's slope factor
};

}  // namespace fleetmpc
