#pragma once
/// Common Eigen aliases. Stacked (fleet) vectors are dynamic and preallocated; per-drone kernels
/// use fixed-size types internally. Ref arguments bind to contiguous segments without copying:
/// never pass an expression (a + b) where a Ref is expected, it would allocate a temporary.
#include <Eigen/Core>
#include <cmath>

#include "fleetmpc/core/abi.hpp"

namespace fleetmpc {

using Vec = Eigen::VectorXd;
using Mat = Eigen::MatrixXd;
using ConstVecRef = Eigen::Ref<const Eigen::VectorXd>;
using VecRef = Eigen::Ref<Eigen::VectorXd>;
using MatRef = Eigen::Ref<Eigen::MatrixXd>;
using Vec3 = Eigen::Vector3d;
using Vec4 = Eigen::Matrix<double, 4, 1>;
using Vec6 = Eigen::Matrix<double, 6, 1>;

/// Wraps an angle to (-pi, pi]. Inline: the common case (already wrapped) is one compare in the
/// tracking cost's gradient.
inline double wrapAngle(double angle) {
  if (angle > -M_PI && angle <= M_PI) return angle;
  // remainder() maps to [-pi, pi]; move -pi to +pi for the half-open interval (-pi, pi].
  const double w = std::remainder(angle, 2.0 * M_PI);
  return w <= -M_PI ? w + 2.0 * M_PI : w;
}

}  // namespace fleetmpc
