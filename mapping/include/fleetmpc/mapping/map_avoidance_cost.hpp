#pragma once
/// Static-map collision avoidance: the paper's sigmoid (eq. 13) of the distance to the nearest
/// occupied voxel, DESIGN.md section 3.
#include <memory>
#include <string>

#include "fleetmpc/core/cost_terms.hpp"
#include "fleetmpc/mapping/distance_field.hpp"

namespace fleetmpc {

/// Distance beyond which the sigmoid b / (1 + exp(-a (d^2 - r^2))) and the norm of its gradient
/// with respect to the position, 2 r a b sigma (1 - sigma), are both below `tolerance` [m].
/// A distance field must be exact at least this far (plus one voxel diagonal for interpolation):
/// where the field saturates the term is flat, so a smaller field would cut the term off while it
/// still pushes. tolerance in (0, b); 1e-9 matches the pair-pruning bound of DESIGN.md section 3.
double requiredFieldDistance(const SigmoidParams& params, double tolerance = 1e-9);

/// One term per drone: J = b / (1 + exp(-a (d^2 - dist(p)^2))), p = x[p_offset .. +3), dist from a
/// shared DistanceField (built once per map). Stage cost only. value/addGradient do not allocate.
class MapAvoidanceCost final : public CostTerm {
 public:
  /// Throws std::invalid_argument if field is null, p_offset < 0, params are invalid, or the
  /// field's max_distance is below requiredFieldDistance(params) + sqrt(3) * resolution.
  MapAvoidanceCost(int p_offset, std::shared_ptr<const DistanceField> field,
                   const SigmoidParams& params);
  std::string name() const override { return "MapAvoidanceCost"; }
  bool stateOnly() const override { return true; }
  void checkSizes(int nx, int nu) const override;
  double value(double t, ConstVecRef x, ConstVecRef u) const override;
  void addGradientKernel(double t, const double* x, const double* u, double* gx,
                         double* gu) const override;
  const SigmoidParams& params() const { return params_; }
  const DistanceField& field() const { return *field_; }
  int positionOffset() const { return p_offset_; }

 private:
  int p_offset_;
  std::shared_ptr<const DistanceField> field_;
  SigmoidParams params_;
  /// Beyond this distance value and gradient are below 1e-12 b (as the pair cut-off): the term
  /// skips the sigmoid, and the map costs only a field lookup where nothing is near.
  double cutoff_ = 0.0;
};

}  // namespace fleetmpc
