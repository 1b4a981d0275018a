#include "fleetmpc/mapping/map_avoidance_cost.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace fleetmpc {

double requiredFieldDistance(const SigmoidParams& p, double tolerance) {
  p.validate();
  if (!(tolerance > 0.0 && tolerance < p.b)) {
    throw std::invalid_argument("requiredFieldDistance: tolerance must be in (0, b) (got " +
                                std::to_string(tolerance) + ")");
  }
  return sigmoidCutoffDistance(p, tolerance / p.b);  // the pair cut-off's rule, in core
}

MapAvoidanceCost::MapAvoidanceCost(int p_offset, std::shared_ptr<const DistanceField> field,
                                   const SigmoidParams& params)
    : p_offset_(p_offset), field_(std::move(field)), params_(params) {
  params_.validate();
  if (p_offset < 0) {
    throw std::invalid_argument("MapAvoidanceCost.p_offset must be >= 0 (got " +
                                std::to_string(p_offset) + ")");
  }
  if (!field_) throw std::invalid_argument("MapAvoidanceCost.field must not be null");
  const double needed = requiredFieldDistance(params_) + std::sqrt(3.0) * field_->resolution();
  if (field_->maxDistance() < needed) {
    throw std::invalid_argument("MapAvoidanceCost: the distance field saturates at " +
                                std::to_string(field_->maxDistance()) + " m but the sigmoid (a = " +
                                std::to_string(params_.a) + ", d = " + std::to_string(params_.d) +
                                ") still acts up to " + std::to_string(needed) +
                                " m; build the field with max_distance >= that");
  }
  cutoff_ = requiredFieldDistance(params_, 1e-12 * params_.b);
}

void MapAvoidanceCost::checkSizes(int nx, int) const {
  requireWithinStage(*this, "x", p_offset_, 3, nx);
}

double MapAvoidanceCost::value(double, ConstVecRef x, ConstVecRef) const {
  const double dist = field_->distance(x.segment<3>(p_offset_));
  if (dist > cutoff_) return 0.0;
  double v, dv;
  sigmoidOfSquaredDistance(params_, dist * dist, &v, &dv);
  return v;
}

void MapAvoidanceCost::addGradientKernel(double, const double* x, const double*, double* gx,
                                         double*) const {
  // Called for every drone, stage and GMRES product: plain doubles, no Eigen segment of a Ref.
  const double* p = x + p_offset_;
  Vec3 grad;
  const double dist = field_->distanceAndGradient(Vec3(p[0], p[1], p[2]), &grad);
  if (dist > cutoff_) return;
  double v, dv;
  sigmoidOfSquaredDistance(params_, dist * dist, &v, &dv);
  const double k = 2.0 * dv * dist;  // d(dist^2)/dp = 2 dist grad(dist)
  double* g = gx + p_offset_;
  g[0] += k * grad[0];
  g[1] += k * grad[1];
  g[2] += k * grad[2];
}

}  // namespace fleetmpc
