#pragma once
/// Static-map collision avoidance: the paper's sigmoid (eq. 13) of the distance to the nearest
/// occupied voxel, docs/design.md.
#include <memory>
#include <string>
#include <vector>

#include "fleetmpc/core/cost_terms.hpp"
#include "fleetmpc/mapping/distance_field.hpp"

namespace fleetmpc {

/// Distance beyond which the sigmoid b / (1 + exp(-a (d^2 - r^2))) and the norm of its gradient
/// with respect to the position, 2 r a b sigma (1 - sigma), are both below `tolerance` [m].
/// A distance field must be exact at least this far (plus one voxel diagonal for interpolation):
/// where the field saturates the term is flat, so a smaller field would cut the term off while it
/// still pushes. tolerance in (0, b); 1e-9 matches the pair-pruning bound of docs/design.md.
double requiredFieldDistance(const SigmoidParams& params, double tolerance = 1e-9);

/// The map term of one or several drones: J = sum_i b / (1 + exp(-a (d^2 - dist(p_i)^2))),
/// p_i = x[p_offsets[i] .. +3), dist from a shared DistanceField (built once per map). A fleet
/// has one such term over all its drones rather than one per drone, so that its drones at all
/// stages are evaluated together, four points per field query (distanceAndGradientBatch) and per
/// vector exp. Stage cost only. value/addGradient do not allocate.
class MapAvoidanceCost final : public CostTerm {
 public:
  /// Throws std::invalid_argument if field is null, there is no offset or one is < 0, params are
  /// invalid, or the field's max_distance is below requiredFieldDistance(params) + sqrt(3) *
  /// resolution.
  MapAvoidanceCost(std::vector<int> p_offsets, std::shared_ptr<const DistanceField> field,
                   const SigmoidParams& params);
  /// One drone.
  MapAvoidanceCost(int p_offset, std::shared_ptr<const DistanceField> field,
                   const SigmoidParams& params)
      : MapAvoidanceCost(std::vector<int>{p_offset}, std::move(field), params) {}
  std::string name() const override { return "MapAvoidanceCost"; }
  bool stateOnly() const override { return true; }
  /// All stages' drones at once in the solver's roll-outs (four points per field query and
  /// per exp), one drone's nine stages too: there the batch cost the update 28 % instead of
  /// 34 % per stage (tools/bench_map_term.sh, 2026-12-15, before the products' expansion).
  bool batchesStages() const override { return true; }
  void addStateGradientOverStages(double t0, double dtau, const double* xs, int stride, int count,
                                  double* gxs) const override;
  /// The continuation's products take the gradient's expansion g(p1) + H(p1) (p - p1) per point,
  /// H = k'(dist) grad(dist) grad(dist)' + k(dist) Hess(dist) with g = k grad(dist) (needs the
  /// four-lane field: AVX2 builds with 32-bit node indices; else 0, evaluated anew).
  int linearizationSize(int count) const override;
  void linearizeOverStages(double t0, double dtau, const double* xs, int stride, int count,
                           double* gxs, double* data) const override;
  void addLinearizedGradientOverStages(const double* xs, int stride, int count, const double* data,
                                       double* gxs) const override;
  void checkSizes(int nx, int nu) const override;
  double value(double t, ConstVecRef x, ConstVecRef u) const override;
  void addGradientKernel(double t, const double* x, const double* u, double* gx,
                         double* gu) const override;
  const SigmoidParams& params() const { return params_; }
  const DistanceField& field() const { return *field_; }
  /// Where each drone's position starts in the stacked state.
  const std::vector<int>& positionOffsets() const { return p_offsets_; }

 private:
  static constexpr int kChunk = 64;  ///< points per batched field query (stack arrays)
  /// addGradientKernel of two or more drones.
  void addGradientOfFleet(const double* x, double* gx) const;
  /// gx[off[l] ..] += the term's gradient at the position x[off[l] ..], l < m <= kChunk; off holds
  /// m rounded up to a multiple of four entries.
  /// With `expansion` (48 doubles per group of four points) also stores each point's position,
  /// gradient and Hessian there (linearizeOverStages).
  void addGradientAtPoints(const double* x, double* gx, const int* off, int m,
                           double* expansion = nullptr) const;
  /// gx[off[l] ..] += the stored expansion at x[off[l] ..] (addLinearizedGradientOverStages).
  void addExpansionAtPoints(const double* x, double* gx, const int* off, int m,
                            const double* expansion) const;
  /// Calls f(index, m, group) for the points (stage k, drone i) at k * stride + offset_i in
  /// chunks of kChunk, index padded to whole groups of four; group: the chunk's first group.
  template <class F>
  void forEachChunk(int stride, int count, F&& f) const;

  std::vector<int> p_offsets_;
  /// p_offsets_ padded to a multiple of four with the last one: whole groups of four lanes.
  std::vector<int> padded_offsets_;
  std::shared_ptr<const DistanceField> field_;
  SigmoidParams params_;
  /// Beyond this distance value and gradient are below 1e-12 b (as the pair cut-off) and the term
  /// is zero (measured: without the cut-off paper_avoidance_map needed 5 instead of 4 GMRES
  /// iterations in the median).
  double cutoff_ = 0.0;
};

}  // namespace fleetmpc
