#pragma once
// What a drone does by itself when the manager stops commanding it, and the checks that keep the
// fleet safe when that happens: the braking envelope of a silent drone, and braking-safe plans.
#include <array>
#include <vector>

#include "fleetmpc/core/velocity_drone_model.hpp"

namespace fleetmpc {

/// Scenario `failsafe:`. Ranges in brackets; YAML keys have the same names.
struct FailsafeSettings {
  /// [s] (0, 10]: time constant of the drone's own hover mode. Hover is an active velocity hold
  /// (the AR.Drone holds position on its downward camera when PCMD's progressive flag is 0; it
  /// does not coast): the body-frame velocities decay as v' = -v / tau, the input that does it
  /// limited to the drone's box (hoverInput). 0.5 s is the strongest hold the velocity model of
  /// eq. (3) with the paper's AR.Drone parameters realises without saturating up to 1 m/s
  /// (u_f = -1.02 v_x); a real drone's figure is measured by its bridge.
  double hover_time_constant = 0.5;
  /// [s] [0, 5]: how long a drone keeps flying its last command when commands stop before it
  /// hovers by itself (the watchdog of the simulator and of the bridges). A fleet configuration
  /// takes it from service.watchdog.
  double command_hold = 0.25;
  /// [m] [0, 50]: braking-safe plans keep the drones' braking paths this far apart; negative: half
  /// of pair_avoidance.d (what Scenario::validate sets it to).
  double min_separation = -1.0;
  /// Check every update that a manager death now would not bring two drones closer than
  /// min_separation, and brake the drones for which it would (BrakingSafetyCheck).
  bool braking_check = true;
  /// Throws std::invalid_argument naming the field when out of range.
  void validate() const;
};

/// The drone's own hover as an input of the velocity model (eq. 3): the body-frame velocities
/// decay with time constant tau (v' = a v + b u = -v / tau), altitude and yaw are held (z' = 0,
/// psi' = 0 where the model's a_z, a_psi allow), every component clamped to [-1, 1].
Vec4 hoverInput(const VelocityDroneParams& p, const Vec6& x, double time_constant);
/// The same for any drone model (DroneModel::hoverInput at its estimate of a first measurement).
Vec4 hoverInput(const DroneModel& m, const Vec6& measured, double time_constant);

/// Closest approach of two paths sampled on the same time base (a[k], b[k] at t = k * step; a
/// path stays at its last point after its end), each moving linearly between samples.
double pathsClearance(const Vec3* a, int na, const Vec3* b, int nb);

/// Where a drone goes when commands stop: its command u held for `hold` seconds, then its own
/// hover, until it has (nearly) stopped.
class BrakingPredictor {
 public:
  static constexpr int kMaxSamples = 128;
  explicit BrakingPredictor(const FailsafeSettings& s);
  /// Writes up to kMaxSamples positions into `out` (out[k] at t = k * step, from the state's time)
  /// and returns their count; the path ends at horizon(hold), where the hover has taken the speed
  /// to e^-4 (2 %) of what it was.
  /// The drone's model m from the measured x (its internal states at rest, initialEstimate).
  int path(const DroneModel& m, const Vec6& x, const Vec4& u, double hold, double step,
           Vec3* out) const;
  /// hold + 4 tau.
  double horizon(double hold) const { return hold + 4.0 * s_.hover_time_constant; }
  /// The sample step that fits a path held for `hold` into kMaxSamples (at least 20 ms).
  double sampleStep(double hold) const;
  const FailsafeSettings& settings() const { return s_; }

 private:
  FailsafeSettings s_;
};

/// The set a silent drone can be in: from its last state, the last command it may have received
/// held until it noticed the silence (`hold`: the manager's staleness delay plus the drone's
/// watchdog), then its own hover; or the hover at once, if it heard the manager's hover command.
/// The union of both paths until the drone stops contains the set it can reach at every moment
/// (the reachable set grows with time and ends there), so the others keep clear of all of it
/// from the first moment of silence on: simpler to hold than a growing set and never smaller.
struct SilentDroneEnvelope {
  static constexpr int kChainPoints = 5;  ///< static obstacles that represent it in the OCP
  std::array<Vec3, 2 * BrakingPredictor::kMaxSamples> points;
  int n = 0;
  Vec3 lo = Vec3::Zero(), hi = Vec3::Zero();  ///< bounding box of the points
  /// kChainPoints points along the path (start, thirds, stop; and the stop of the hover at once),
  /// each an obstacle with the pair sigmoid: a chain of balls over the envelope, gaps below d.
  std::array<Vec3, kChainPoints> chain;

  void compute(const BrakingPredictor& b, const DroneModel& p, const Vec6& last_state,
               const Vec4& last_command, double hold);
  /// Smallest distance from q to the envelope's points.
  double distance(const Vec3& q) const;
};

/// Braking-safe plans. If the manager died right after this update, every drone would fly its
/// command for the hold time and then hover; this check predicts those braking paths for all
/// drones at once (same time base) and, for every pair whose paths come closer than
/// min_separation, or a drone whose path comes that close to a silent drone's envelope, replaces
/// the commands by the drones' own hover (braking now), which shortens their paths; repeated
/// until no new drone brakes. The model of the OCP and of the simulator's hover alike.
/// Allocation-free after reserve().
class BrakingSafetyCheck {
 public:
  explicit BrakingSafetyCheck(const FailsafeSettings& s);
  void reserve(int drones);
  /// models/states/commands: per controlled drone; `brake` (out): 1 where the drone must hover
  /// now. commands of braking drones become their hover input. silent: envelopes of the drones
  /// that are not commanded (may be null with n_silent 0). Returns the number of drones braked.
  int apply(const std::vector<const DroneModel*>& models, const std::vector<Vec6>& states,
            std::vector<Vec4>* commands, std::vector<char>* brake,
            const SilentDroneEnvelope* const* silent, int n_silent);
  /// After apply(): the smallest clearance between the final paths (any pair, or to a silent
  /// envelope) of those within min_separation of each other's bounding boxes; +inf when none is.
  /// Below min_separation when braking could not help (the drones were already too close at their
  /// speeds).
  double minClearance() const { return min_clearance_; }
  double minSeparation() const { return s_.min_separation; }
  const FailsafeSettings& settings() const { return s_; }

 private:
  void predict(int i, const DroneModel& p, const Vec6& x, const Vec4& u, double hold);
  double pathClearance(int i, int j) const;
  double silentClearance(int i, const SilentDroneEnvelope& e) const;

  FailsafeSettings s_;
  BrakingPredictor predictor_;
  double step_ = 0.0;  ///< sample step of every path in one apply() (the longest hold's)
  std::vector<std::array<Vec3, BrakingPredictor::kMaxSamples>> paths_;
  std::vector<int> counts_;
  std::vector<Vec3> lo_, hi_;
  double min_clearance_ = 0.0;
};

}  // namespace fleetmpc
