#pragma once
#include <memory>
#include <string>
#include <vector>

#include "fleetmpc/core/cost_terms.hpp"

namespace fleetmpc {

/// An unordered drone pair, by index into the fleet (i < j).
struct DronePair {
  int i = 0, j = 0;
  bool operator==(const DronePair& o) const { return i == o.i && j == o.j; }
};

/// The pairs whose avoidance terms are evaluated in the current update, and the drones' offsets in
/// the stacked state. Shared by the pair terms; the controller refreshes `pairs` between updates
/// (PairPruner), never during a solve. Sorted, so the summation order does not depend on how the
/// pairs were found.
struct PairSet {
  std::vector<int> x_offsets;    ///< drone i's state starts at x_offsets[i]
  std::vector<DronePair> pairs;  ///< capacity reserved for all pairs: refreshing never allocates
  void setAllPairs();
};

/// Drone-drone avoidance, one sigmoid of eq. (13) per pair in the set, p = p_i, o = p_j, on the
/// predicted positions of both: the gradient goes to both drones (equal and opposite).
class PairwiseSigmoidCost final : public CostTerm {
 public:
  PairwiseSigmoidCost(std::shared_ptr<const PairSet> pairs, const SigmoidParams& params);
  std::string name() const override { return "PairwiseSigmoidCost"; }
  void checkSizes(int nx, int nu) const override;
  bool stateOnly() const override { return true; }
  double value(double t, ConstVecRef x, ConstVecRef u) const override;
  void addGradientKernel(double t, const double* x, const double* u, double* gx,
                         double* gu) const override;
  /// Stage-batched (CostTerm::batchesStages), so that the continuation's directional products
  /// take the pairs' first-order expansion about the base roll-out (state-only and smooth, as the
  /// map term): per pair in reach at the base, g(e) = c + J e with J = dg/de there (symmetric
  /// 3 x 3) and c = g(e1) - J e1, nine multiply-adds instead of a distance and an exponential.
  bool batchesStages() const override { return true; }
  /// (1 + 11 P) doubles per stage, P = M (M - 1) / 2 (every pair may be in reach); 0 (products
  /// evaluated anew) past kMaxLinearizationDoubles.
  int linearizationSize(int count) const override;
  void linearizeOverStages(double t0, double dtau, const double* xs, int stride, int count,
                           double* gxs, double* data) const override;
  void addLinearizedGradientOverStages(const double* xs, int stride, int count, const double* data,
                                       double* gxs) const override;
  /// 4 M doubles (32 MB): past it (about M = 280 at N = 10) the products evaluate the pairs anew.
  static constexpr long long kMaxLinearizationDoubles = 4LL * 1024 * 1024;
  const SigmoidParams& params() const { return params_; }

 private:
  friend class PairAvoidanceCost;
  /// g += the gradient of one pair's b sigma with respect to both drones (e = p_i - p_j, dv its
  /// derivative with respect to |e|^2).
  static void addPairGradient(double dv, double ex, double ey, double ez, int oi, int oj,
                              double* g);
  std::shared_ptr<const PairSet> pairs_;
  SigmoidParams params_;
  double cutoff2_;  ///< beyond: value and gradient below 1e-12 b, skipped
};

/// A right-hand rule as a cost: near another drone, relative rotation counter-clockwise (seen from
/// above) is rewarded,
///   L = -beta * sigma(|p_i - p_j|^2) * ((p_i - p_j) x (w_i - w_j))_z,
/// with sigma the sigmoid of eq. (13) at height 1 and w = R(psi) (v_x, v_y) the world-frame
/// velocity. Every drone passing another thus keeps it on its left, the same for all. Pure
/// repulsion is a potential and cannot turn a head-on approach sideways: on an exactly symmetric
/// start (antipodal swap) every drone stops in front of the others. This term depends on the
/// velocities and breaks that symmetry deterministically; it vanishes when drones are far apart.
class PairRotationBiasCost final : public CostTerm {
 public:
  /// x_offsets in `pairs` are of VelocityDroneModel blocks (x, y, z, psi, vx, vy).
  PairRotationBiasCost(std::shared_ptr<const PairSet> pairs, const SigmoidParams& shape,
                       double beta);
  std::string name() const override { return "PairRotationBiasCost"; }
  bool reentrant() const override { return false; }  // frames_: scratch of a call
  void checkSizes(int nx, int nu) const override;
  bool stateOnly() const override { return true; }
  double value(double t, ConstVecRef x, ConstVecRef u) const override;
  void addGradientKernel(double t, const double* x, const double* u, double* gx,
                         double* gu) const override;

 private:
  friend class PairAvoidanceCost;
  /// Drone i's yaw trig and world-frame velocity w = R(psi) (vx, vy) at the current call's
  /// state, computed once per drone and call rather than once per pair (scratch: the solver is
  /// single-threaded; sized with the pair set).
  struct DroneFrame {
    double c, s, wx, wy;
    unsigned stamp;
  };
  const DroneFrame& frame(const double* x, int i) const;
  /// Starts a new call: invalidates the frames (resizing them if the fleet changed, the only
  /// time this allocates).
  void nextCall() const;
  /// g += the gradient of one pair's L (e = p_i - p_j; s, ds: sigma at height 1 and its
  /// derivative with respect to |e|^2), into both drones' positions, yaws and velocities.
  static void addPairGradient(double beta, double s, double ds, const DroneFrame& fi,
                              const DroneFrame& fj, double ex, double ey, double ez, int oi, int oj,
                              double* g);
  std::shared_ptr<const PairSet> pairs_;
  SigmoidParams shape_;  ///< b = 1
  double beta_;
  double cutoff2_;
  mutable std::vector<DroneFrame> frames_;
  mutable unsigned call_ = 0;
};

/// The fleet's pair avoidance with the right-hand rule: PairwiseSigmoidCost and
/// PairRotationBiasCost of the same pairs and sigmoid (a, d) in one pass. Both need sigma(r^2) of
/// every pair in reach, so each costs one exponential and one distance instead of two; value and
/// gradient are the two terms' sum (test), computed by the two terms' own per-pair code.
class PairAvoidanceCost final : public CostTerm {
 public:
  /// beta > 0: the right-hand rule's weight (with beta = 0 use PairwiseSigmoidCost alone).
  PairAvoidanceCost(std::shared_ptr<const PairSet> pairs, const SigmoidParams& params, double beta);
  std::string name() const override { return "PairAvoidanceCost"; }
  bool reentrant() const override { return false; }  // PairRotationBiasCost's scratch
  void checkSizes(int nx, int nu) const override;
  bool stateOnly() const override { return true; }
  double value(double t, ConstVecRef x, ConstVecRef u) const override;
  void addGradientKernel(double t, const double* x, const double* u, double* gx,
                         double* gu) const override;

 private:
  PairwiseSigmoidCost sigmoid_;
  PairRotationBiasCost bias_;
};

/// Finds the pairs that can interact in this update with a uniform grid over the predicted
/// positions: each drone's horizon is bounded by a box, inflated by half the cut-off distance plus
/// a slack for how far the update may move the plan; boxes that overlap are candidates, kept if
/// the two drones come within cut-off + 2 slack at some stage. Pairs farther apart than the
/// cut-off at every stage contribute below 1e-12 b and are skipped. Cost O(M) at constant
/// density; no allocation after construction.
class PairPruner {
 public:
  PairPruner(int drones, double cutoff, double slack);
  /// states: (N+1) stacked states of nx each (the solver's X); writes the candidates into `out`
  /// (sorted, i < j).
  void findPairs(const Vec& states, int nx, int stages, const std::vector<int>& x_offsets,
                 std::vector<DronePair>* out);
  double cutoff() const { return cutoff_; }

 private:
  struct Entry {
    long long cell;
    int drone;
    bool operator<(const Entry& o) const {
      return cell < o.cell || (cell == o.cell && drone < o.drone);
    }
  };
  double cutoff_, slack_;
  std::vector<Vec3> lo_, hi_;
  std::vector<Entry> entries_;
};

}  // namespace fleetmpc
