#pragma once
/// Common Eigen aliases. Stacked (fleet) vectors are dynamic and preallocated; per-drone kernels use
/// fixed-size types internally. Ref arguments bind to contiguous segments without copying: never pass
/// an expression (a + b) where a Ref is expected, it would allocate a temporary.
#include <Eigen/Core>

namespace fleetmpc {

using Vec = Eigen::VectorXd;
using Mat = Eigen::MatrixXd;
using ConstVecRef = Eigen::Ref<const Eigen::VectorXd>;
using VecRef = Eigen::Ref<Eigen::VectorXd>;
using MatRef = Eigen::Ref<Eigen::MatrixXd>;
using Vec3 = Eigen::Vector3d;
using Vec4 = Eigen::Matrix<double, 4, 1>;
using Vec6 = Eigen::Matrix<double, 6, 1>;

/// Wraps an angle to (-pi, pi].
double wrapAngle(double angle);

}  // namespace fleetmpc
