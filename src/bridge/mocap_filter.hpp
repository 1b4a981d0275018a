#pragma once
// Motion capture in: poses (position + yaw) of one rigid body become the state of eq. (3) the
// manager needs, [x, y, z, psi, vx, vy] with body-frame velocities, as the paper does with its
// OptiTrack (velocities by filtered finite differences of the positions, rotated by -psi: the
// inverse of eq. 2/3). Sanity checks first: a pose that jumps, a stream that stops (lost
// markers), a pose of another rigid body, non-finite values or an old stamp are not used, and
// the filter says so (an event); no state is produced until the poses are sane again.
#include <cstdint>
#include <string>

#include "fleetmpc/core/types.hpp"

namespace fleetmpc::bridge {

struct MocapSettings {
  /// alpha-beta filter gains per world axis (position correction alpha, velocity beta), (0, 1]
  /// and (0, 2): tuned on the simulator's noise (test MocapFilter.TunedGainsOnTheSquare,
  /// docs/driver-guide.md "Motion capture").
  double alpha = 0.2, beta = 0.08;
  /// [m] a pose farther than this from the prediction is a jump, (0, 10].
  double max_jump = 0.3;
  /// [s] no pose this long: lost (markers occluded), (0, 5].
  double lost_after = 0.1;
  /// Poses that must agree with each other before a (re)started body is published, [2, 100].
  int warmup = 3;
  /// The rigid body's name the poses must carry (PoseStamped header.frame_id); empty: any.
  std::string body;
};

struct MocapPose {
  int64_t stamp_ns = 0;
  Vec3 position = Vec3::Zero();
  double qw = 1, qx = 0, qy = 0, qz = 0;  ///< orientation (need not be normalised)
  std::string body;                       ///< the rigid body's name in the sample
};

class MocapFilter {
 public:
  explicit MocapFilter(const MocapSettings& s) : s_(s) {}
  enum class Verdict {
    kState,      ///< *state holds the new state
    kWarmingUp,  ///< sane, but not enough poses yet since the (re)start
    kRejected,   ///< not used: *why says which check (event code: pose_jump, wrong_body, bad_pose,
                 ///< old_pose)
  };
  Verdict add(const MocapPose& p, Vec6* state, std::string* why, std::string* text);
  /// Whether the stream stopped: true once per loss (the event), when no pose came for
  /// lost_after. The next pose restarts the filter (warm-up).
  bool checkLost(int64_t now_stamp_ns, std::string* text);
  bool tracking() const { return warm_ >= s_.warmup && !lost_; }

 private:
  void restart(const Vec3& p, int64_t stamp);
  MocapSettings s_;
  bool started_ = false, lost_ = false;
  int warm_ = 0;
  int64_t stamp_ns_ = 0;
  Vec3 pos_ = Vec3::Zero(), vel_ = Vec3::Zero();
  // A run of jumped poses that agree with each other: the body really is there (a re-acquired
  // marker set after a glitch); after warmup of them the filter restarts on them.
  int jumped_ = 0;
  Vec3 jump_pos_ = Vec3::Zero();
  int64_t jump_stamp_ = 0;
};

/// Yaw of a quaternion (also not normalised); NaN for a zero or non-finite one.
double yawOf(double qw, double qx, double qy, double qz);

}  // namespace fleetmpc::bridge
