#include "mocap_filter.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

namespace fleetmpc::bridge {

double yawOf(double qw, double qx, double qy, double qz) {
  const double n2 = qw * qw + qx * qx + qy * qy + qz * qz;
  if (!std::isfinite(n2) || n2 < 0.25) return std::numeric_limits<double>::quiet_NaN();
  return std::atan2(2.0 * (qw * qz + qx * qy), qw * qw + qx * qx - qy * qy - qz * qz);
}

void MocapFilter::restart(const Vec3& p, int64_t stamp) {
  started_ = true;
  lost_ = false;
  warm_ = 1;
  pos_ = p;
  vel_.setZero();
  stamp_ns_ = stamp;
  jumped_ = 0;
}

MocapFilter::Verdict MocapFilter::add(const MocapPose& p, Vec6* state, std::string* why,
                                      std::string* text) {
  char t[128];
  const double psi = yawOf(p.qw, p.qx, p.qy, p.qz);
  if (!s_.body.empty() && p.body != s_.body) {
    *why = "wrong_body";
    *text = "pose of rigid body '" + p.body + "', expected '" + s_.body + "'";
    return Verdict::kRejected;
  }
  if (!p.position.allFinite() || !std::isfinite(psi)) {
    *why = "bad_pose";
    *text = "non-finite position or a zero quaternion";
    return Verdict::kRejected;
  }
  if (!started_ || lost_) {
    restart(p.position, p.stamp_ns);
    return Verdict::kWarmingUp;
  }
  const double dt = (p.stamp_ns - stamp_ns_) * 1e-9;
  if (dt <= 0.0) {
    *why = "old_pose";
    std::snprintf(t, sizeof t, "stamp %.3f s not after the last pose's", dt);
    *text = t;
    return Verdict::kRejected;
  }
  // alpha-beta: predict with the velocity, correct by the residual (a steady-state Kalman
  // filter of a constant-velocity model: no lag on a ramp, little on the square's turns).
  const Vec3 predicted = pos_ + vel_ * dt;
  const Vec3 r = p.position - predicted;
  if (r.norm() > s_.max_jump) {
    // A run of jumped poses consistent among themselves is where the body is: restart there.
    const double jdt = (p.stamp_ns - jump_stamp_) * 1e-9;
    if (jumped_ > 0 && (p.position - jump_pos_).norm() < s_.max_jump * std::max(1.0, jdt * 10)) {
      ++jumped_;
    } else {
      jumped_ = 1;
    }
    jump_pos_ = p.position;
    jump_stamp_ = p.stamp_ns;
    if (jumped_ >= s_.warmup) {
      restart(p.position, p.stamp_ns);
      *why = "pose_jump";
      *text = "the body is consistently elsewhere: filter restarted there";
      return Verdict::kWarmingUp;
    }
    *why = "pose_jump";
    std::snprintf(t, sizeof t, "pose %.3f m from the prediction (max_jump %.3f m)", r.norm(),
                  s_.max_jump);
    *text = t;
    return Verdict::kRejected;
  }
  jumped_ = 0;
  if (warm_ == 1) {
    vel_ = (p.position - pos_) / dt;  // the first difference starts the velocity
    pos_ = p.position;
  } else {
    pos_ = predicted + s_.alpha * r;
    vel_ += (s_.beta / dt) * r;
  }
  stamp_ns_ = p.stamp_ns;
  if (warm_ < s_.warmup) ++warm_;
  if (warm_ < s_.warmup) return Verdict::kWarmingUp;
  // World velocity into the body (vehicle) frame: the inverse of eq. (2)/(3)'s rotation by psi.
  const double c = std::cos(psi), sn = std::sin(psi);
  // Positions as measured (mocap noise is millimetres; filtering them would only add lag).
  *state << p.position, psi, c * vel_[0] + sn * vel_[1], -sn * vel_[0] + c * vel_[1];
  return Verdict::kState;
}

bool MocapFilter::checkLost(int64_t now_stamp_ns, std::string* text) {
  if (!started_ || lost_) return false;
  const double gap = (now_stamp_ns - stamp_ns_) * 1e-9;
  if (gap <= s_.lost_after) return false;
  lost_ = true;
  char t[96];
  std::snprintf(t, sizeof t, "no pose for %.3f s (lost_after %.3f s): no state", gap,
                s_.lost_after);
  *text = t;
  return true;
}

}  // namespace fleetmpc::bridge
