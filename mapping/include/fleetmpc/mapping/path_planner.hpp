#pragma once
/// Global paths on the distance field: which points a drone may start at or be sent to (free,
/// outside the keep-out, inside the flight volume, connected through free space), the shortest
/// path between two such points whose clearance is at least the keep-out plus a margin (A* on a
/// grid of the field's nodes, coarsened when the margin allows), shortened by line of sight, and
/// a carrot that moves along it for the local MPC. No fleet, no DDS: the layers above wire it.
#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "fleetmpc/core/types.hpp"
#include "fleetmpc/mapping/distance_field.hpp"
#include "fleetmpc/mapping/occupancy_map.hpp"

namespace fleetmpc {

struct PathPlannerSettings {
  /// [m] The map's keep-out (the map sigmoid's d): no point of a path is nearer to an occupied
  /// voxel centre than this, > 0.
  double keep_out = 0.5;
  /// [m] Grid cells a path may use keep at least keep_out + margin, (0, 10]. A grid edge between
  /// two such cells dips by at most sqrt(3)/2 cell (the field is 1-Lipschitz), so the default cell
  /// keeps every grid path at >= keep_out + margin / 2.
  double margin = 0.1;
  /// [m] Grid cell; 0: the field's resolution times the largest k >= 1 with sqrt(3) k h <= margin.
  /// Else in [resolution, 10].
  double cell = 0.0;
  /// [m] A target needs at least this clearance (0: keep_out): nearer, the map term's push at the
  /// target outweighs the tracking cost's pull by more than the arrival tolerance, and the drone
  /// would settle off it (map_scenario computes it from the sigmoid and the weights).
  double hold_clearance = 0.0;
  /// Weight of the clearance penalty in the search: a step into a cell of clearance r costs its
  /// length times 1 + w ((c - r) / (c - keep_out))^2 for r < c = max(hold_clearance, keep_out +
  /// margin), [0, 1e3]. Paths then pass through the middle of doors and round corners at a
  /// distance instead of skimming them, where the map term's barrier would stop the drone.
  double clearance_weight = 5.0;
  /// Refuse a grid of more cells than this, >= 8 (12 bytes per cell while searching, 5 held).
  std::size_t max_cells = 50'000'000;
  void validate() const;
};

/// Why a point cannot be a start or a target.
enum class PointFault {
  kNone,
  kOutsideVolume,  ///< outside the flight volume the planner covers
  kOccupied,       ///< inside an occupied voxel (or unknown space counted as occupied)
  kKeepOut,        ///< free, but nearer to an occupied voxel than the keep-out
  kNotConnected,   ///< no path through free space (with the margin) to the drone
  kTooNearToHold,  ///< a target nearer than hold_clearance: the map term would push the drone off
};
const char* toString(PointFault f);

struct PointCheck {
  PointFault fault = PointFault::kNone;
  double clearance = 0.0;  ///< field distance at the point [m]
  bool has_nearest = false;
  Vec3 nearest_free = Vec3::Zero();  ///< the nearest grid cell a path may use (see checkPoint)
  double nearest_distance = 0.0;     ///< from the point to nearest_free [m]
  bool ok() const { return fault == PointFault::kNone; }
};

struct PlanStats {
  double seconds = 0.0;
  int expansions = 0;          ///< A* cells closed
  double grid_length = 0.0;    ///< of the A* path [m]
  double length = 0.0;         ///< of the returned path [m]
  double min_clearance = 0.0;  ///< field distance along the returned path (sampled at h / 2) [m]
};

/// A sphere a path must stay out of besides the map: another drone parked or stuck on the way
/// (the layer above gives its position and the pair spacing as the radius).
struct PathBlocker {
  Vec3 centre = Vec3::Zero();
  double radius = 0.0;
};

/// Scratch of one A* search (12 bytes per grid cell, sized at first use): one per thread.
struct PathSearchScratch {
  std::vector<float> g;
  std::vector<int32_t> parent;
  std::vector<uint32_t> stamp;  ///< 2 gen: open, 2 gen + 1: closed
  std::vector<std::pair<float, int32_t>> heap;
  uint32_t gen = 0;
};

/// The free space of a flight volume on a grid, its connected components and A* on it.
/// Immutable after construction: checkPoint and plan may run on several threads (each plan with
/// its own scratch).
class PathPlanner {
 public:
  /// flight_box: where drones may be (the arena shrunk by its margin, within the field's volume).
  /// Throws std::invalid_argument for bad settings, MapError when the box misses the field or the
  /// grid would exceed max_cells.
  PathPlanner(std::shared_ptr<const OccupancyMap> map, std::shared_ptr<const DistanceField> field,
              const Box3& flight_box, const PathPlannerSettings& settings);

  /// Can p be a start (from == nullptr) or a target of a drone at *from? On a fault,
  /// nearest_free is the nearest usable grid cell centre, in the component of *from when from is
  /// given and usable. No allocation.
  PointCheck checkPoint(const Vec3& p, const Vec3* from = nullptr) const;
  /// "(x, y, z) is inside an occupied voxel; nearest free point (x, y, z), 0.42 m away" into
  /// buf (snprintf: no allocation).
  static void describe(const Vec3& p, const PointCheck& c, char* buf, std::size_t size);

  /// Shortest grid path from `from` to `to` (both must pass checkPoint), shortened by line of
  /// sight (segments keep >= keep_out + margin / 2). Returns false, path empty, when either point
  /// fails (why: its check) or the search finds no path. path: from, corners..., to.
  bool plan(const Vec3& from, const Vec3& to, PathSearchScratch* scratch, std::vector<Vec3>* path,
            PlanStats* stats = nullptr, PointCheck* why = nullptr) const;
  /// The same, keeping every grid cell and every segment of the path out of the blockers too (a
  /// blocker that holds `from` or `to` is ignored: the drone is leaving it, or it parks at the
  /// goal). False, path empty, when the blockers close every way (why: kNotConnected).
  bool plan(const Vec3& from, const Vec3& to, const std::vector<PathBlocker>& blockers,
            PathSearchScratch* scratch, std::vector<Vec3>* path, PlanStats* stats = nullptr,
            PointCheck* why = nullptr) const;

  /// Where a drone at p can wait off another drone's way (the right of way through a passage
  /// that fits one drone at a time): the usable grid cell centre nearest to p, in p's component,
  /// within `radius` of it, that a drone can hold at (hold_clearance), at least `away` from every
  /// segment of the polyline line[0..n) and from `avoid` (the other drone). False: none.
  bool waitPoint(const Vec3& p, const Vec3* line, int n, const Vec3& avoid, double away,
                 double radius, Vec3* out) const;

  /// Smallest field distance along the segment, sampled every half field resolution.
  double segmentClearance(const Vec3& a, const Vec3& b) const;

  const PathPlannerSettings& settings() const { return s_; }
  double cell() const { return cell_; }
  const std::array<int, 3>& dims() const { return n_; }
  std::size_t cellCount() const { return free_.size(); }
  std::size_t freeCellCount() const { return free_count_; }
  int componentCount() const { return components_; }
  const Box3& box() const { return box_; }
  const DistanceField& field() const { return *field_; }
  double buildSeconds() const { return build_seconds_; }

 private:
  int index(int i, int j, int k) const { return i + n_[0] * (j + n_[1] * k); }
  Vec3 centre(int idx) const;
  /// The nearest usable cell the point reaches in a straight line keeping the keep-out, among the
  /// cells within margin + 2 cells; -1: none.
  int attach(const Vec3& p) const;
  /// Nearest usable cell centre to p in `component` (-1: any) with at least `clearance`; -1: none.
  int nearestCell(const Vec3& p, int component, double clearance) const;
  bool occupiedAt(const Vec3& p) const;

  std::shared_ptr<const OccupancyMap> map_;
  std::shared_ptr<const DistanceField> field_;
  PathPlannerSettings s_;
  Box3 box_;
  double cell_ = 0.0;
  std::array<int, 3> n_{0, 0, 0};
  std::vector<uint8_t> free_;   ///< cell usable: clearance >= keep_out + margin
  std::vector<int32_t> label_;  ///< connected component (26-neighbours), -1 where not free
  std::vector<float> penalty_;  ///< per free cell: the extra cost factor of a step into it
  std::size_t free_count_ = 0;
  int components_ = 0;
  double build_seconds_ = 0.0;
};

/// Follows a path: a carrot `lookahead` ahead of the drone's progress along it, pulled back while
/// the straight line from the drone to it would come nearer than `clearance` to an occupied voxel
/// (the MPC flies towards the carrot). Reports the carrot blocked when even the drone's own
/// projection on the path is not in clear sight.
class PathTracker {
 public:
  void setPath(std::vector<Vec3> path);
  void clear() { path_.clear(); }
  bool active() const { return !path_.empty(); }
  const std::vector<Vec3>& path() const { return path_; }
  /// The carrot for a drone at p. No allocation.
  Vec3 carrot(const Vec3& p, double lookahead, const PathPlanner& planner, double clearance);
  bool blocked() const { return blocked_; }
  /// Arc length of the drone's progress and of the whole path [m].
  double progress() const { return s_; }
  double length() const { return cum_.empty() ? 0.0 : cum_.back(); }
  /// The point at arc length s (clamped to the path); the path must not be empty.
  Vec3 at(double s) const;

 private:
  std::vector<Vec3> path_;
  std::vector<double> cum_;  ///< arc length at each vertex
  double s_ = 0.0;
  bool blocked_ = false;
};

/// Another drone as the re-planning round parked drones sees it.
struct NearbyDrone {
  int id = 0;  ///< the right of way in a mutual stall goes to the smaller id
  Vec3 position = Vec3::Zero();
  double speed = 0.0;  ///< horizontal [m/s]
  /// Not on a way of its own: at its goal, without a path, or silent (stale, lost: it hovers
  /// wherever its last command took it). Only parked drones are planned round.
  bool parked = false;
  /// A silent drone's braking envelope (the points the MPC keeps out of, as obstacles): each one a
  /// blocker instead of the position alone. Null: the position.
  const Vec3* envelope = nullptr;
  int envelope_points = 0;
  /// Its path (en route; null: none), which a drone that yields to it waits off.
  const Vec3* path = nullptr;
  int path_points = 0;
};

struct StallReplanSettings {
  /// [m] The pair keep-out; 0: no re-planning round drones (a single drone).
  double pair_keep_out = 0.0;
  /// [m] Added to the pair keep-out for the blockers' radius (the planner's margin).
  double margin = 0.1;
  int stalled_updates = 10;     ///< in a row, before the path is planned round the parked drones
  double stalled_speed = 0.1;   ///< [m/s] slower than this is stalled (and another drone parked)
  double ahead_spacings = 2.5;  ///< another drone within this many pair keep-outs ahead
  int max_replans = 4;          ///< tries per target
  double replan_every = 3.0;    ///< [s] at most one try this often
  double arrival_radius = 0.1;  ///< [m] within twice this of its goal a drone is at its goal
  /// Right of way: in a mutual stall the drone with the larger id waits off the other's path
  /// (PathPlanner::waitPoint, at most this far) until the other is by; false: left to the MPC.
  bool right_of_way = true;
  double wait_radius = 4.0;  ///< [m]
  /// The wait point keeps this many pair keep-outs (plus the margin) off the other's path: at
  /// one the pair term's barrier there (b / 2 at d) still stops the other in passing.
  double wait_spacings = 1.5;
  double yield_timeout = 30.0;  ///< [s] a wait ends after this at the latest
};

/// What StallReplan::update asks of the caller.
enum class StallAction {
  kNone,
  kRound,   ///< plan to the goal again round the blockers (parked drones)
  kYield,   ///< plan to the wait point (blockers: the drone it yields to)
  kResume,  ///< the other is by: plan to the goal again
};

/// Re-planning round parked drones (issue 18, item 3), one per drone, the same in `run` and
/// `serve`: after stalled_updates updates in a row slower than stalled_speed, short of the goal,
/// with another drone within ahead_spacings pair keep-outs on the way to the carrot, the path
/// is planned again keeping the parked drones near it out by the pair keep-out plus the margin.
/// At most max_replans tries per target and one every replan_every (hysteresis: a drone brushed
/// aside for a moment keeps its path, and two ways are not flapped between). Two drones en route
/// that stall on each other are left to the MPC and the pair plan check: planning each round the
/// other only sends them to meet again.
class StallReplan {
 public:
  explicit StallReplan(const StallReplanSettings& s = {}) : s_(s) {}
  /// A new target: the tries start again.
  void newTarget() {
    replans_ = 0;
    stalled_ = 0;
    yielding_ = false;
  }
  /// Once per update of drone `id` at p that follows a path (tracking: it has one) towards
  /// goal, its last carrot `carrot`; last_plan_t: when its path was last planned (for any
  /// reason). kRound: *blockers filled with the parked drones among `others` to plan round.
  /// kYield (right_of_way): a mutual stall with a drone of smaller id en route (others[
  /// yieldOther()]); *blockers holds it, and with a planner *wait is where to wait off its path
  /// (PathPlanner::waitPoint). Without one (`serve`: the search runs on its path worker) the
  /// caller finds the wait point and tells it by setWait, or endYield when there is none.
  /// kResume: after a yield, the other is by (or parked, or gone, or the wait timed out). No
  /// allocation when *blockers has the capacity.
  StallAction update(double t, double last_plan_t, int id, const Vec3& p, double speed,
                     const Vec3& goal, const Vec3& carrot, bool tracking, const NearbyDrone* others,
                     int n_others, std::vector<PathBlocker>* blockers,
                     const PathPlanner* planner = nullptr, Vec3* wait = nullptr);
  /// The wait kYield asked for cannot be planned: the drone keeps its path.
  void endYield() { yielding_ = false; }
  /// The wait point found for the last kYield (when update had no planner).
  void setWait(const Vec3& w) {
    wait_ = w;
    wait_known_ = true;
  }
  /// Index into update's `others` of the drone the last kYield gives way to.
  int yieldOther() const { return static_cast<int>(yield_other_); }
  /// [m] How far a wait point keeps off the other's path.
  double waitAway() const { return s_.wait_spacings * s_.pair_keep_out + s_.margin; }
  /// Waiting off another drone's way (after kYield, until kResume).
  bool yielding() const { return yielding_; }
  int yields() const { return yields_; }
  /// The try that update() asked for was made (found a way or not): counted.
  void tried() {
    ++replans_;
    stalled_ = 0;
  }
  /// Any plan (a new target, a blocked carrot) restarts the stall count.
  void planned() { stalled_ = 0; }
  int replans() const { return replans_; }
  int stalledUpdates() const { return stalled_; }
  const StallReplanSettings& settings() const { return s_; }

 private:
  StallReplanSettings s_;
  int stalled_ = 0;
  int replans_ = 0;
  int yields_ = 0;
  bool yielding_ = false;
  int yield_to_ = 0;  ///< the other's id
  double yield_t_ = 0.0;
  Vec3 wait_ = Vec3::Zero();
  bool wait_known_ = false;
  long yield_other_ = -1;
};

}  // namespace fleetmpc
