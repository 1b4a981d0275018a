#pragma once
/// The plan check before every command (issue 18, item 4), shared by `run` and `serve`. The map
/// part takes the distance field as a StaticClearance (the map wiring in src/ provides it).
#include <array>
#include <cmath>
#include <vector>

#include "fleetmpc/fleet/braking.hpp"
#include "fleetmpc/fleet/controller.hpp"

namespace fleetmpc {

/// A static clearance for the plan check (the map's distance field; fleet knows no maps): the
/// distance at a point and a bound on its slope, with which a path is cleared between the points
/// where it was evaluated.
struct StaticClearance {
  double (*distance)(const void* field, const Vec3& p) = nullptr;
  const void* field = nullptr;
  /// Bound on |grad distance|. A trilinear interpolant of an exact distance transform has each
  /// partial derivative within [-1, 1] (every node difference is at most one spacing): sqrt(3).
  double lipschitz = 1.7320508075688772;
};

/// Settings of the plan check. below: keep-out minus plan_check_tolerance [m] (<= 0: that part
/// is not checked).
struct PlanCheckSettings {
  int stages = 0;             ///< predicted points checked: 1..stages
  double period = 0.1;        ///< [s] how long a command is flown before the next check
  double map_below = 0.0;     ///< against the static clearance
  double pair_below = 0.0;    ///< between drones
  FailsafeSettings failsafe;  ///< the hover the brake commands (hover_time_constant)
};

/// What made a plan unsafe (the first fault found for the drone).
enum class PlanFault {
  kNone,
  kNotOk,        ///< the update did not converge (status not ok)
  kMapStage,     ///< a predicted point
  kMapSegment,   ///< a point between two predicted points
  kMapBraking,   ///< the braking path: this command for one period, then the drone's hover
  kPairStage,    ///< two predictions at the same stage
  kPairBraking,  ///< two braking paths at the same time
};
const char* toString(PlanFault f);

struct PlanVerdict {
  PlanFault fault = PlanFault::kNone;
  int stage = 0;          ///< kMapStage, kMapSegment (the segment's first stage), kPairStage
  double t = 0.0;         ///< [s] along the braking path (kMapBraking, kPairBraking)
  double distance = 0.0;  ///< [m] to the map or to the other drone there
  Vec3 at = Vec3::Zero();
  int other = -1;  ///< controller index of the other drone (pair faults)
};

/// The plan check before every command (issue 18, item 4; docs/safety.md, "The plan check"), for
/// `run` and `serve` alike. A drone's plan is accepted only if (map part) its predicted points and
/// the straight segments between them stay at least map_below from the map, and so does its
/// braking path: the command it is about to fly held for one period, then its own hover, from its
/// measured state, until it stops. A drone that is refused brakes to hover now, and its braking
/// path is then the hover from where it is, the tail of the braking path accepted one period
/// before. (Pair part) two drones' predictions at the same stage, and their braking paths at the
/// same time (flying or braking, as decided), must stay pair_below apart; a conflict refuses the
/// drones of the pair that fly, and the check repeats until no more are refused. Invariant: when
/// every drone's last accepted braking path was clear, whatever the check refuses now falls back
/// on a path already found clear, so no drone is ever left without a clear way to stop. Below
/// map_below / pair_below where a drone already is (pushed there), "clear" means no nearer than it
/// is, so that it may fly out. Allocation-free after reserve().
class PlanChecker {
 public:
  PlanChecker(const PlanCheckSettings& s, const StaticClearance& map);
  void reserve(int drones);
  /// states: measured, commands: what each drone flies unless refused, per controller index;
  /// ok: the update converged. unsafe (out, droneCount() entries): 1 where the drone must brake;
  /// verdicts (out) why. Returns the number of drones refused.
  int check(const FleetController& c, const std::vector<Vec6>& states,
            const std::vector<Vec4>& commands, bool ok, std::vector<char>* unsafe);
  const std::vector<PlanVerdict>& verdicts() const { return verdicts_; }
  /// Smallest clearance of the accepted drones' braking paths to the map in the last check (+inf
  /// without a map part), and between any two braking paths (+inf: no pair in reach).
  double mapBrakingClearance() const { return map_clearance_; }
  double pairBrakingClearance() const { return pair_clearance_; }
  const PlanCheckSettings& settings() const { return s_; }

  /// Walks the braking path (u for `hold` seconds, then the hover until the speed has decayed)
  /// against the map: the smallest clearance met, or the first below `below` (with its time and
  /// point). The held period is its chord (pushed out by the sagitta), the free hover's rest one
  /// segment; a saturated hover is walked, the field evaluated only where the slope bound from
  /// the last evaluation no longer clears the path (docs/safety.md, "The plan check").
  double walkBraking(const DroneModel& m, const Vec6& x, const Vec4& u, double hold, double below,
                     double* t_at, Vec3* at) const;
  /// Clearance of the straight segment a-b (distances da, db at its ends) from below: true when
  /// every point of it is at least `below` from the map: the slope bound from both ends, else
  /// samples, each step as far as the bound clears from the last one but at least 1/64 of the
  /// segment (there only the samples are checked).
  bool segmentClear(const Vec3& a, double da, const Vec3& b, double db, double below, double* worst,
                    Vec3* at) const;

 private:
  double field(const Vec3& p) const { return map_.distance(map_.field, p); }
  void predictPair(int i, const DroneModel& m, const Vec6& x, const Vec4& u, bool braking);
  double pathClearance(int i, int j) const;

  PlanCheckSettings s_;
  StaticClearance map_;
  BrakingPredictor predictor_;
  double step_ = 0.02;
  std::vector<PlanVerdict> verdicts_;
  std::vector<std::array<Vec3, BrakingPredictor::kMaxSamples>> paths_;
  std::vector<int> counts_;
  std::vector<double> reach_;
  double map_clearance_ = 0.0, pair_clearance_ = 0.0;
};

}  // namespace fleetmpc
