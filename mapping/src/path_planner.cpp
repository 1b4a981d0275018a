#include "fleetmpc/mapping/path_planner.hpp"

#include <octomap/OcTree.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>

namespace fleetmpc {
namespace {

constexpr double kSqrt3 = 1.7320508075688772;
// [m] how far short of the drone a blocker nearer than its radius is cut (StallReplan).
constexpr double kBlockerGap = 0.05;

// The 26 neighbours of a cell and their step lengths in cells.
struct Neighbours {
  int di[26], dj[26], dk[26];
  float len[26];
  Neighbours() {
    int n = 0;
    for (int k = -1; k <= 1; ++k) {
      for (int j = -1; j <= 1; ++j) {
        for (int i = -1; i <= 1; ++i) {
          if (i == 0 && j == 0 && k == 0) continue;
          di[n] = i;
          dj[n] = j;
          dk[n] = k;
          len[n] = static_cast<float>(std::sqrt(double(i * i + j * j + k * k)));
          ++n;
        }
      }
    }
  }
};
const Neighbours kNeighbours;

// The exact 26-connected grid distance (in cells) between two cells: admissible and consistent.
float octile(int dx, int dy, int dz) {
  int a = std::abs(dx), b = std::abs(dy), c = std::abs(dz);
  if (a < b) std::swap(a, b);
  if (b < c) std::swap(b, c);
  if (a < b) std::swap(a, b);
  return static_cast<float>(a + (std::sqrt(2.0) - 1.0) * b + (kSqrt3 - std::sqrt(2.0)) * c);
}

}  // namespace

const char* toString(PointFault f) {
  switch (f) {
    case PointFault::kNone:
      return "free";
    case PointFault::kOutsideVolume:
      return "outside the flight volume";
    case PointFault::kOccupied:
      return "inside an occupied voxel";
    case PointFault::kKeepOut:
      return "inside the map keep-out";
    case PointFault::kNotConnected:
      return "not connected to the drone through free space";
    case PointFault::kTooNearToHold:
      return "too near the map to hold (the map term would push the drone off it)";
  }
  return "?";
}

void PathPlannerSettings::validate() const {
  auto bad = [](const std::string& what) {
    throw std::invalid_argument("PathPlannerSettings: " + what);
  };
  if (!(keep_out > 0.0 && keep_out <= 50.0)) bad("keep_out must be in (0, 50] m");
  if (!(margin > 0.0 && margin <= 10.0)) bad("margin must be in (0, 10] m");
  if (!(cell == 0.0 || (cell > 0.0 && cell <= 10.0))) bad("cell must be 0 or in (0, 10] m");
  if (max_cells < 8) bad("max_cells must be >= 8");
  if (!(hold_clearance >= 0.0 && hold_clearance <= 50.0))
    bad("hold_clearance must be in [0, 50] m");
  if (!(clearance_weight >= 0.0 && clearance_weight <= 1e3))
    bad("clearance_weight must be in [0, 1e3]");
}

PathPlanner::PathPlanner(std::shared_ptr<const OccupancyMap> map,
                         std::shared_ptr<const DistanceField> field, const Box3& flight_box,
                         const PathPlannerSettings& settings)
    : map_(std::move(map)), field_(std::move(field)), s_(settings) {
  s_.validate();
  if (!map_ || !field_) throw std::invalid_argument("PathPlanner: null map or field");
  const auto t0 = std::chrono::steady_clock::now();
  const double h = field_->resolution();
  if (s_.cell == 0.0) {
    cell_ = h * std::max(1.0, std::floor(s_.margin / (kSqrt3 * h)));
  } else {
    if (s_.cell < h - 1e-12) {
      throw std::invalid_argument("PathPlanner: cell " + std::to_string(s_.cell) +
                                  " m is finer than the map's resolution " + std::to_string(h));
    }
    cell_ = s_.cell;
  }
  const Box3& v = field_->requestedVolume();
  box_.min = flight_box.min.cwiseMax(v.min);
  box_.max = flight_box.max.cwiseMin(v.max);
  if (!(box_.min.array() < box_.max.array()).all()) {
    throw MapError("map '" + map_->source() + "': the flight volume does not overlap the map");
  }
  std::size_t total = 1;
  for (int a = 0; a < 3; ++a) {
    n_[a] = std::max(1, static_cast<int>(std::floor((box_.max[a] - box_.min[a]) / cell_)));
    total *= static_cast<std::size_t>(n_[a]);
  }
  if (total > s_.max_cells) {
    throw MapError("map '" + map_->source() + "': a path grid of " + std::to_string(total) +
                   " cells exceeds max_cells " + std::to_string(s_.max_cells) +
                   " (a larger planner cell or a smaller volume)");
  }
  free_.assign(total, 0);
  label_.assign(total, -1);
  penalty_.assign(total, 0.0f);
  const double need = s_.keep_out + s_.margin;
  const double comfort = std::max(s_.hold_clearance, need);
  for (std::size_t idx = 0; idx < total; ++idx) {
    const double r = field_->distance(centre(static_cast<int>(idx)));
    if (r >= need) {
      free_[idx] = 1;
      ++free_count_;
      if (r < comfort) {
        const double x = (comfort - r) / (comfort - s_.keep_out);
        penalty_[idx] = static_cast<float>(s_.clearance_weight * x * x);
      }
    }
  }
  // Connected components by flood fill: a target in another component is refused at once,
  // without a search over the whole grid.
  std::vector<int32_t> queue;
  queue.reserve(1024);
  for (std::size_t seed = 0; seed < total; ++seed) {
    if (!free_[seed] || label_[seed] >= 0) continue;
    const int32_t comp = components_++;
    label_[seed] = comp;
    queue.clear();
    queue.push_back(static_cast<int32_t>(seed));
    for (std::size_t q = 0; q < queue.size(); ++q) {
      const int c = queue[q];
      const int ci = c % n_[0], cj = (c / n_[0]) % n_[1], ck = c / (n_[0] * n_[1]);
      for (int e = 0; e < 26; ++e) {
        const int i = ci + kNeighbours.di[e], j = cj + kNeighbours.dj[e],
                  k = ck + kNeighbours.dk[e];
        if (i < 0 || j < 0 || k < 0 || i >= n_[0] || j >= n_[1] || k >= n_[2]) continue;
        const int nb = index(i, j, k);
        if (!free_[nb] || label_[nb] >= 0) continue;
        label_[nb] = comp;
        queue.push_back(nb);
      }
    }
  }
  build_seconds_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

Vec3 PathPlanner::centre(int idx) const {
  const int i = idx % n_[0], j = (idx / n_[0]) % n_[1], k = idx / (n_[0] * n_[1]);
  return box_.min + cell_ * Vec3(i + 0.5, j + 0.5, k + 0.5);
}

bool PathPlanner::occupiedAt(const Vec3& p) const {
  const Occupancy o = map_->occupancyAt(p);
  return o == Occupancy::kOccupied ||
         (o == Occupancy::kUnknown && field_->unknownSpace() == UnknownSpace::kOccupied);
}

double PathPlanner::segmentClearance(const Vec3& a, const Vec3& b) const {
  const double len = (b - a).norm();
  const double step = 0.5 * field_->resolution();
  const int n = std::max(1, static_cast<int>(std::ceil(len / step)));
  double m = std::numeric_limits<double>::infinity();
  for (int s = 0; s <= n; ++s) m = std::min(m, field_->distance(a + (b - a) * (double(s) / n)));
  return m;
}

int PathPlanner::attach(const Vec3& p) const {
  if (!box_.contains(p)) return -1;
  int c[3];
  for (int a = 0; a < 3; ++a) {
    c[a] = std::clamp(static_cast<int>(std::floor((p[a] - box_.min[a]) / cell_)), 0, n_[a] - 1);
  }
  const int r = static_cast<int>(std::ceil(s_.margin / cell_)) + 2;
  int best = -1;
  double best_d = std::numeric_limits<double>::infinity();
  for (int k = std::max(0, c[2] - r); k <= std::min(n_[2] - 1, c[2] + r); ++k) {
    for (int j = std::max(0, c[1] - r); j <= std::min(n_[1] - 1, c[1] + r); ++j) {
      for (int i = std::max(0, c[0] - r); i <= std::min(n_[0] - 1, c[0] + r); ++i) {
        const int idx = index(i, j, k);
        if (!free_[idx]) continue;
        const double d = (centre(idx) - p).norm();
        if (d >= best_d) continue;
        if (segmentClearance(p, centre(idx)) < s_.keep_out) continue;
        best = idx;
        best_d = d;
      }
    }
  }
  return best;
}

int PathPlanner::nearestCell(const Vec3& p, int component, double clearance) const {
  int best = -1;
  double best_d2 = std::numeric_limits<double>::infinity();
  for (std::size_t idx = 0; idx < free_.size(); ++idx) {
    if (!free_[idx] || (component >= 0 && label_[idx] != component)) continue;
    const double d2 = (centre(static_cast<int>(idx)) - p).squaredNorm();
    if (d2 < best_d2 && (clearance <= s_.keep_out + s_.margin ||
                         field_->distance(centre(static_cast<int>(idx))) >= clearance)) {
      best_d2 = d2;
      best = static_cast<int>(idx);
    }
  }
  return best;
}

PointCheck PathPlanner::checkPoint(const Vec3& p, const Vec3* from) const {
  PointCheck c;
  if (!p.allFinite()) {
    c.fault = PointFault::kOutsideVolume;
    return c;
  }
  c.clearance = field_->distance(p);
  int from_comp = -1;
  if (from) {
    const int a = attach(*from);
    if (a >= 0) from_comp = label_[a];
  }
  int cell = -1;
  if (!box_.contains(p)) {
    c.fault = PointFault::kOutsideVolume;
  } else if (occupiedAt(p)) {
    c.fault = PointFault::kOccupied;
  } else if (c.clearance < s_.keep_out) {
    c.fault = PointFault::kKeepOut;
  } else if ((cell = attach(p)) < 0 || (from && from_comp >= 0 && label_[cell] != from_comp) ||
             (from && from_comp < 0)) {
    c.fault = PointFault::kNotConnected;
  } else if (from && c.clearance < s_.hold_clearance) {
    c.fault = PointFault::kTooNearToHold;
  }
  if (c.ok()) return c;
  const int n = nearestCell(p, from_comp, from ? s_.hold_clearance : 0.0);
  if (n >= 0) {
    c.has_nearest = true;
    c.nearest_free = centre(n);
    c.nearest_distance = (c.nearest_free - p).norm();
  }
  return c;
}

void PathPlanner::describe(const Vec3& p, const PointCheck& c, char* buf, std::size_t size) {
  if (c.has_nearest) {
    std::snprintf(buf, size,
                  "(%.3f, %.3f, %.3f) is %s (clearance %.3f m); nearest free point (%.3f, %.3f, "
                  "%.3f), %.3f m away",
                  p.x(), p.y(), p.z(), toString(c.fault), c.clearance, c.nearest_free.x(),
                  c.nearest_free.y(), c.nearest_free.z(), c.nearest_distance);
  } else {
    std::snprintf(buf, size, "(%.3f, %.3f, %.3f) is %s (clearance %.3f m); no free point", p.x(),
                  p.y(), p.z(), toString(c.fault), c.clearance);
  }
}

bool PathPlanner::plan(const Vec3& from, const Vec3& to, PathSearchScratch* scratch,
                       std::vector<Vec3>* path, PlanStats* stats, PointCheck* why) const {
  static const std::vector<PathBlocker> kNone;
  return plan(from, to, kNone, scratch, path, stats, why);
}

namespace {

/// Arc length along the polyline line[0..n) (n >= 2) of its point nearest to q.
double arcOnPolyline(const Vec3* line, int n, const Vec3& q) {
  double best = std::numeric_limits<double>::infinity(), arc = 0.0, at = 0.0;
  for (int s = 0; s + 1 < n; ++s) {
    const Vec3 ab = line[s + 1] - line[s];
    const double len2 = ab.squaredNorm();
    const double u = len2 > 0.0 ? std::clamp((q - line[s]).dot(ab) / len2, 0.0, 1.0) : 0.0;
    const double d2 = (line[s] + u * ab - q).squaredNorm();
    if (d2 < best) {
      best = d2;
      at = arc + u * std::sqrt(len2);
    }
    arc += std::sqrt(len2);
  }
  return at;
}

double segmentPointDistance(const Vec3& a, const Vec3& b, const Vec3& p) {
  const Vec3 ab = b - a;
  const double l2 = ab.squaredNorm();
  const double t = l2 > 0.0 ? std::clamp((p - a).dot(ab) / l2, 0.0, 1.0) : 0.0;
  return (a + t * ab - p).norm();
}

}  // namespace

bool PathPlanner::plan(const Vec3& from, const Vec3& to, const std::vector<PathBlocker>& all,
                       PathSearchScratch* scratch, std::vector<Vec3>* path, PlanStats* stats,
                       PointCheck* why) const {
  const auto t0 = std::chrono::steady_clock::now();
  path->clear();
  PlanStats st;
  PointCheck chk = checkPoint(from);
  if (chk.ok()) chk = checkPoint(to, &from);
  if (why) *why = chk;
  if (!chk.ok()) return false;
  // Blockers holding an end cannot be avoided; the others are (few: a linear scan per cell).
  std::vector<PathBlocker> blockers;
  for (const PathBlocker& b : all) {
    if ((b.centre - from).norm() > b.radius && (b.centre - to).norm() > b.radius)
      blockers.push_back(b);
  }
  auto blockedSegment = [&](const Vec3& a, const Vec3& b) {
    for (const PathBlocker& k : blockers) {
      if (segmentPointDistance(a, b, k.centre) < k.radius) return true;
    }
    return false;
  };
  auto blockedCell = [&](int idx) {
    if (blockers.empty()) return false;
    const Vec3 c = centre(idx);
    for (const PathBlocker& k : blockers) {
      if ((c - k.centre).squaredNorm() < k.radius * k.radius) return true;
    }
    return false;
  };
  const double need = s_.keep_out + 0.5 * s_.margin;
  if (!blockedSegment(from, to) &&
      segmentClearance(from, to) >=
          std::max(need, std::min({std::max(s_.hold_clearance, s_.keep_out + s_.margin),
                                   field_->distance(from), field_->distance(to)}))) {
    // In clear sight (also a target where the drone already is): the straight line.
    path->push_back(from);
    path->push_back(to);
    st.length = st.grid_length = (to - from).norm();
    st.min_clearance = segmentClearance(from, to);
    st.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (stats) *stats = st;
    return true;
  }
  const int start = attach(from), goal = attach(to);
  PathSearchScratch& sc = *scratch;
  const std::size_t total = free_.size();
  if (sc.g.size() != total) {
    sc.g.assign(total, 0.0f);
    sc.parent.assign(total, -1);
    sc.stamp.assign(total, 0);
    sc.gen = 0;
  }
  if (sc.gen >= 0x7ffffffe) {
    std::fill(sc.stamp.begin(), sc.stamp.end(), 0u);
    sc.gen = 0;
  }
  const uint32_t open = 2 * (++sc.gen), closed = open + 1;
  const int gi = goal % n_[0], gj = (goal / n_[0]) % n_[1], gk = goal / (n_[0] * n_[1]);
  // Weighted A* (heuristic times kGreed): at most kGreed times the shortest grid cost, and far
  // fewer cells expanded on large 3D grids; the line-of-sight pass shortens the path anyway.
  constexpr float kGreed = 1.5f;
  auto heuristic = [&](int i, int j, int k) { return kGreed * octile(i - gi, j - gj, k - gk); };
  auto cmp = [](const std::pair<float, int32_t>& a, const std::pair<float, int32_t>& b) {
    return a.first > b.first;
  };
  sc.heap.clear();
  sc.g[start] = 0.0f;
  sc.parent[start] = -1;
  sc.stamp[start] = open;
  {
    const int si = start % n_[0], sj = (start / n_[0]) % n_[1], sk = start / (n_[0] * n_[1]);
    sc.heap.push_back({heuristic(si, sj, sk), start});
  }
  bool found = false;
  while (!sc.heap.empty()) {
    std::pop_heap(sc.heap.begin(), sc.heap.end(), cmp);
    const int c = sc.heap.back().second;
    sc.heap.pop_back();
    if (sc.stamp[c] == closed) continue;  // a stale entry
    sc.stamp[c] = closed;
    ++st.expansions;
    if (c == goal) {
      found = true;
      break;
    }
    const int ci = c % n_[0], cj = (c / n_[0]) % n_[1], ck = c / (n_[0] * n_[1]);
    const float gc = sc.g[c];
    for (int e = 0; e < 26; ++e) {
      const int i = ci + kNeighbours.di[e], j = cj + kNeighbours.dj[e], k = ck + kNeighbours.dk[e];
      if (i < 0 || j < 0 || k < 0 || i >= n_[0] || j >= n_[1] || k >= n_[2]) continue;
      const int nb = index(i, j, k);
      if (!free_[nb] || sc.stamp[nb] == closed || blockedCell(nb)) continue;
      const float g = gc + kNeighbours.len[e] * (1.0f + penalty_[nb]);
      if (sc.stamp[nb] == open && g >= sc.g[nb]) continue;
      sc.stamp[nb] = open;
      sc.g[nb] = g;
      sc.parent[nb] = c;
      sc.heap.push_back({g + heuristic(i, j, k), nb});
      std::push_heap(sc.heap.begin(), sc.heap.end(), cmp);
    }
  }
  if (!found) {  // cannot happen within one component; kept as a refusal, never a wrong path
    if (why) why->fault = PointFault::kNotConnected;
    return false;
  }
  // The grid path, from start to goal, between the two points themselves.
  std::vector<Vec3> raw;
  raw.push_back(to);
  for (int c = goal; c >= 0; c = sc.parent[c]) raw.push_back(centre(c));
  raw.push_back(from);
  std::reverse(raw.begin(), raw.end());
  for (std::size_t k = 1; k < raw.size(); ++k) st.grid_length += (raw[k] - raw[k - 1]).norm();
  // Line of sight: from each kept corner, the farthest grid vertex still seen at the clearance
  // the grid path kept on that stretch (capped at the comfortable one and at least the margin's
  // half: a grid edge keeps that with the default cell), so shortening never skims nearer.
  const double comfort = std::max(s_.hold_clearance, s_.keep_out + s_.margin);
  path->push_back(raw.front());
  std::size_t i = 0;
  while (i + 1 < raw.size()) {
    std::size_t j = i + 1;
    double kept = std::min(comfort, field_->distance(raw[j]));
    while (j + 1 < raw.size()) {
      const double next_kept = std::min(kept, field_->distance(raw[j + 1]));
      if (segmentClearance(raw[i], raw[j + 1]) < std::max(need, next_kept) ||
          blockedSegment(raw[i], raw[j + 1]))
        break;
      kept = next_kept;
      ++j;
    }
    path->push_back(raw[j]);
    i = j;
  }
  st.min_clearance = std::numeric_limits<double>::infinity();
  for (std::size_t k = 1; k < path->size(); ++k) {
    st.length += ((*path)[k] - (*path)[k - 1]).norm();
    st.min_clearance = std::min(st.min_clearance, segmentClearance((*path)[k - 1], (*path)[k]));
  }
  if (path->size() < 2) st.min_clearance = field_->distance(from);
  st.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (stats) *stats = st;
  return true;
}

void PathTracker::setPath(std::vector<Vec3> path) {
  path_ = std::move(path);
  cum_.assign(path_.size(), 0.0);
  for (std::size_t k = 1; k < path_.size(); ++k)
    cum_[k] = cum_[k - 1] + (path_[k] - path_[k - 1]).norm();
  s_ = 0.0;
  blocked_ = false;
}

Vec3 PathTracker::at(double s) const {
  if (s <= 0.0) return path_.front();
  for (std::size_t k = 1; k < path_.size(); ++k) {
    if (s <= cum_[k]) {
      const double seg = cum_[k] - cum_[k - 1];
      const double t = seg > 0.0 ? (s - cum_[k - 1]) / seg : 1.0;
      return path_[k - 1] + t * (path_[k] - path_[k - 1]);
    }
  }
  return path_.back();
}

Vec3 PathTracker::carrot(const Vec3& p, double lookahead, const PathPlanner& planner,
                         double clearance) {
  if (path_.empty()) return p;
  if (path_.size() == 1) return path_.front();
  // Progress: the projection of p on the path nearest to it within one lookahead past the last
  // progress (never backwards: a drone pushed aside by another does not rewind the path).
  double best_s = s_, best_d2 = (at(s_) - p).squaredNorm();
  for (std::size_t k = 1; k < path_.size(); ++k) {
    if (cum_[k] < s_) continue;
    if (cum_[k - 1] > s_ + lookahead) break;
    const Vec3 a = path_[k - 1], ab = path_[k] - path_[k - 1];
    const double l2 = ab.squaredNorm();
    const double t = l2 > 0.0 ? std::clamp((p - a).dot(ab) / l2, 0.0, 1.0) : 0.0;
    const double s = cum_[k - 1] + t * (cum_[k] - cum_[k - 1]);
    if (s < s_ || s > s_ + lookahead) continue;
    const double d2 = (a + t * ab - p).squaredNorm();
    if (d2 < best_d2) {
      best_d2 = d2;
      best_s = s;
    }
  }
  s_ = best_s;
  // The carrot lookahead ahead, pulled back (halving) until the straight flight to it is clear.
  double ahead = lookahead;
  for (int it = 0; it < 6; ++it) {
    const Vec3 c = at(s_ + ahead);
    if (planner.segmentClearance(p, c) >= clearance) {
      blocked_ = false;
      return c;
    }
    ahead *= 0.5;
  }
  blocked_ = planner.segmentClearance(p, at(s_)) < clearance;
  return at(s_);
}

bool PathPlanner::waitPoint(const Vec3& p, const Vec3* line, int n, const Vec3& avoid, double away,
                            double radius, Vec3* out) const {
  const int from = attach(p);
  if (from < 0) return false;
  const int comp = label_[from];
  const double hold = std::max(s_.hold_clearance, s_.keep_out + s_.margin);
  int lo[3], hi[3];
  for (int a = 0; a < 3; ++a) {
    lo[a] = std::max(0, static_cast<int>(std::floor((p[a] - radius - box_.min[a]) / cell_)));
    hi[a] =
        std::min(n_[a] - 1, static_cast<int>(std::floor((p[a] + radius - box_.min[a]) / cell_)));
  }
  double best_d2 = radius * radius;
  int best = -1;
  for (int k = lo[2]; k <= hi[2]; ++k) {
    for (int j = lo[1]; j <= hi[1]; ++j) {
      for (int i = lo[0]; i <= hi[0]; ++i) {
        const int idx = index(i, j, k);
        if (!free_[idx] || label_[idx] != comp) continue;
        const Vec3 c = centre(idx);
        const double d2 = (c - p).squaredNorm();
        if (d2 >= best_d2 || (c - avoid).norm() < away) continue;
        bool clear = true;
        for (int s = 0; s + 1 < n && clear; ++s)
          clear = segmentPointDistance(line[s], line[s + 1], c) >= away;
        if (n == 1) clear = (c - line[0]).norm() >= away;
        if (!clear || field_->distance(c) < hold) continue;
        best = idx;
        best_d2 = d2;
      }
    }
  }
  if (best < 0) return false;
  *out = centre(best);
  return true;
}

StallAction StallReplan::update(double t, double last_plan_t, int id, const Vec3& p, double speed,
                                const Vec3& goal, const Vec3& carrot, bool tracking,
                                const NearbyDrone* others, int n_others,
                                std::vector<PathBlocker>* blockers, const PathPlanner* planner,
                                Vec3* wait) {
  blockers->clear();
  const double d = s_.pair_keep_out;
  if (yielding_) {
    // Waiting off the other's way: resume once the other's progress along its path is
    // ahead_spacings pair keep-outs beyond the point of its path nearest to the wait point (it is
    // by), when it parks or is gone, or after yield_timeout.
    const NearbyDrone* o = nullptr;
    for (int j = 0; j < n_others && !o; ++j) {
      if (others[j].id == yield_to_) o = &others[j];
    }
    bool resume = o == nullptr || o->parked || t - yield_t_ >= s_.yield_timeout;
    if (!resume && wait_known_ && o->path_points > 1) {
      resume = arcOnPolyline(o->path, o->path_points, o->position) >
               arcOnPolyline(o->path, o->path_points, wait_) + s_.ahead_spacings * d;
    }
    if (!resume) return StallAction::kNone;
    yielding_ = false;
    stalled_ = 0;
    return StallAction::kResume;
  }
  bool other_ahead = false;
  const NearbyDrone* ahead = nullptr;
  if (d > 0.0 && tracking && (goal - p).norm() > 2.0 * s_.arrival_radius &&
      speed < s_.stalled_speed) {
    const Vec3 heading = (carrot - p).norm() > 1e-6 ? Vec3(carrot - p) : Vec3(goal - p);
    for (int j = 0; j < n_others && !other_ahead; ++j) {
      const Vec3 r = others[j].position - p;
      other_ahead = r.norm() < s_.ahead_spacings * d && r.dot(heading) > 0.0;
      if (other_ahead) ahead = &others[j];
    }
  }
  stalled_ = other_ahead ? stalled_ + 1 : 0;
  if (stalled_ < s_.stalled_updates || replans_ >= s_.max_replans ||
      t - last_plan_t < s_.replan_every)
    return StallAction::kNone;
  // A blocker holding the drone itself is dropped by the planner (it cannot be avoided): one
  // nearer than the keep-out and the margin is shrunk to just short of the drone, so that the
  // path still goes round it.
  const double radius = d + s_.margin;
  const auto push = [&](const Vec3& centre) {
    const double r = std::min(radius, (centre - p).norm() - kBlockerGap);
    if (r > 0.0) blockers->push_back({centre, r});
  };
  for (int j = 0; j < n_others; ++j) {
    const NearbyDrone& o = others[j];
    if (!o.parked || o.speed >= s_.stalled_speed) continue;
    if ((o.position - p).norm() > 2.0 * s_.ahead_spacings * d) continue;
    if (o.envelope == nullptr || o.envelope_points <= 0) {
      push(o.position);
    } else {
      for (int k = 0; k < o.envelope_points; ++k) push(o.envelope[k]);
    }
  }
  if (!blockers->empty()) return StallAction::kRound;
  // A mutual stall with a drone en route (it is stalled on this one too): the larger id gives
  // way, waiting off the other's path; planning each round the other would send them to meet
  // again.
  if (!s_.right_of_way || ahead == nullptr || ahead->parked || ahead->id > id ||
      ahead->speed >= s_.stalled_speed)
    return StallAction::kNone;
  wait_known_ = planner != nullptr;
  if (planner) {
    const Vec3* line = ahead->path_points > 0 ? ahead->path : &ahead->position;
    const int n = ahead->path_points > 0 ? ahead->path_points : 1;
    if (!planner->waitPoint(p, line, n, ahead->position, waitAway(), s_.wait_radius, &wait_)) {
      ++replans_;  // no place to wait here: counted, so that it is not searched every update
      stalled_ = 0;
      return StallAction::kNone;
    }
    if (wait) *wait = wait_;
  }
  yield_other_ = ahead - others;
  push(ahead->position);
  yielding_ = true;
  ++yields_;
  ++replans_;
  stalled_ = 0;
  yield_to_ = ahead->id;
  yield_t_ = t;
  return StallAction::kYield;
}

}  // namespace fleetmpc
