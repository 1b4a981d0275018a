// Path planning on the distance field (mapping/path_planner.hpp): start and target checks with the
// nearest free point, connectivity, A* paths that keep the keep-out plus margin, the carrot.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "fleetmpc/mapping/distance_field.hpp"
#include "fleetmpc/mapping/map_spec.hpp"
#include "fleetmpc/mapping/occupancy_map.hpp"
#include "fleetmpc/mapping/path_planner.hpp"

namespace fleetmpc {
namespace {

namespace fs = std::filesystem;

struct World {
  std::shared_ptr<const OccupancyMap> map;
  std::shared_ptr<const DistanceField> field;
  std::unique_ptr<PathPlanner> planner;
};

World makeWorld(std::shared_ptr<const OccupancyMap> map, DistanceFieldSettings fs_settings,
                const Box3& box, double keep_out) {
  World w;
  w.map = std::move(map);
  w.field = std::make_shared<DistanceField>(*w.map, fs_settings);
  PathPlannerSettings s;
  s.keep_out = keep_out;
  w.planner = std::make_unique<PathPlanner>(w.map, w.field, box, s);
  return w;
}

World fromSpec(const std::string& yaml, const Box3& box, double keep_out) {
  const fs::path dir = fs::path(testing::TempDir()) / "fleetmpc_path_planner";
  fs::create_directories(dir);
  // One file per test: ctest runs them in parallel.
  const fs::path spec =
      dir / (std::string(testing::UnitTest::GetInstance()->current_test_info()->name()) + ".yaml");
  std::ofstream(spec) << yaml;
  auto map = std::make_shared<OccupancyMap>(makeMap(loadMapSpec(spec.string()), spec.string()));
  DistanceFieldSettings s;
  s.unknown = UnknownSpace::kOccupied;
  return makeWorld(map, s, box, keep_out);
}

Box3 box(double x0, double y0, double z0, double x1, double y1, double z1) {
  Box3 b;
  b.min = Vec3(x0, y0, z0);
  b.max = Vec3(x1, y1, z1);
  return b;
}

// The factory hall of config/maps/factory_shelves.yaml, flown in the arena 0.3 m inside the hall.
World factory() {
  auto map = std::make_shared<OccupancyMap>(makeMap(
      loadMapSpec(std::string(FLEETMPC_MAP_CONFIG_DIR) + "/factory_shelves.yaml"), "factory"));
  DistanceFieldSettings s;
  s.max_distance = 3.5;
  return makeWorld(map, s, box(0.3, 0.3, 0.3, 19.7, 9.7, 2.7), 0.5);
}

// Every segment of the path keeps the keep-out plus half the margin, and the path joins the two
// points exactly.
void expectSafePath(const World& w, const std::vector<Vec3>& path, const Vec3& a, const Vec3& b) {
  ASSERT_GE(path.size(), 2u);
  EXPECT_EQ(path.front(), a);
  EXPECT_EQ(path.back(), b);
  const double keep_out = w.planner->settings().keep_out;
  for (std::size_t k = 1; k < path.size(); ++k) {
    // The first and last legs join the points to the grid at the keep-out itself.
    const double need =
        (k == 1 || k + 1 == path.size()) ? keep_out : keep_out + 0.5 * w.planner->settings().margin;
    EXPECT_GE(w.planner->segmentClearance(path[k - 1], path[k]), need - 1e-9) << "segment " << k;
  }
}

TEST(PathPlanner, GoalInsideAShelfIsRefusedWithTheNearestFreePoint) {
  const World w = factory();
  const Vec3 start(1.0, 3.5, 1.5), shelf(3.0, 2.0, 1.0);  // first shelf: x 2..4.5, y 1.6..2.4
  const PointCheck c = w.planner->checkPoint(shelf, &start);
  EXPECT_EQ(c.fault, PointFault::kOccupied);
  ASSERT_TRUE(c.has_nearest);
  // The shelf's face is 0.4 m from that point in y; the nearest usable cell keeps 0.6 m from it.
  EXPECT_NEAR(c.nearest_distance, 0.4 + 0.6, 0.15);
  EXPECT_TRUE(w.planner->checkPoint(c.nearest_free, &start).ok());
  char text[256];
  PathPlanner::describe(shelf, c, text, sizeof text);
  EXPECT_NE(std::string(text).find("(3.000, 2.000, 1.000) is inside an occupied voxel"),
            std::string::npos)
      << text;
  EXPECT_NE(std::string(text).find("nearest free point"), std::string::npos) << text;
}

TEST(PathPlanner, StartInsideAShelfAndInsideTheKeepOutAreRefused) {
  const World w = factory();
  EXPECT_EQ(w.planner->checkPoint(Vec3(3.0, 2.0, 1.0)).fault, PointFault::kOccupied);
  // 0.3 m from the first shelf's face (y = 1.6): inside the 0.5 m keep-out.
  const PointCheck c = w.planner->checkPoint(Vec3(3.0, 1.3, 1.0));
  EXPECT_EQ(c.fault, PointFault::kKeepOut);
  EXPECT_NEAR(c.clearance, 0.3, 0.06);
  EXPECT_EQ(w.planner->checkPoint(Vec3(3.0, 1.3, 5.0)).fault, PointFault::kOutsideVolume);
  EXPECT_EQ(w.planner->checkPoint(Vec3(1.0, 3.5, 1.5)).fault, PointFault::kNone);
}

TEST(PathPlanner, GoalInAClosedRoomIsNotConnected) {
  // A 10 x 6 m hall with a closed 3 x 3 m room (walls 0.2 m thick, floor to ceiling) in a corner.
  const World w = fromSpec(
      "resolution: 0.1\nbounds: {min: [0, 0, 0], max: [10, 6, 3]}\nshapes:\n"
      "  - {type: wall, from: [6, 2.5], to: [10, 2.5], thickness: 0.2}\n"
      "  - {type: wall, from: [6, 0], to: [6, 2.5], thickness: 0.2}\n",
      box(0.3, 0.3, 0.3, 9.7, 5.7, 2.7), 0.4);
  const Vec3 start(2, 4, 1.5), room(8, 1.2, 1.5);
  EXPECT_TRUE(w.planner->checkPoint(room).ok());  // fine as a start of its own
  const PointCheck c = w.planner->checkPoint(room, &start);
  EXPECT_EQ(c.fault, PointFault::kNotConnected);
  ASSERT_TRUE(c.has_nearest);
  EXPECT_TRUE(w.planner->checkPoint(c.nearest_free, &start).ok());  // outside the room
  EXPECT_GT(c.nearest_free.y(), 2.5);
  PathSearchScratch scratch;
  std::vector<Vec3> path;
  PointCheck why;
  EXPECT_FALSE(w.planner->plan(start, room, &scratch, &path, nullptr, &why));
  EXPECT_TRUE(path.empty());
  EXPECT_EQ(why.fault, PointFault::kNotConnected);
  EXPECT_GE(w.planner->componentCount(), 2);
}

TEST(PathPlanner, DetourAroundTheShelvesKeepsTheMargin) {
  const World w = factory();
  // From the aisle below the middle row to the one above it: around a row's end.
  const Vec3 a(9.0, 3.5, 1.5), b(9.0, 6.5, 1.5);
  PathSearchScratch scratch;
  std::vector<Vec3> path;
  PlanStats st;
  ASSERT_TRUE(w.planner->plan(a, b, &scratch, &path, &st));
  expectSafePath(w, path, a, b);
  EXPECT_GT(st.length, 3.0 + 1.0);  // not through the shelves
  EXPECT_LE(st.length, st.grid_length + 1e-9);
  EXPECT_GT(path.size(), 2u);
  // The row's height is 2.2 m and the hall 3 m: no way over it keeps 0.6 m on both sides, so the
  // path goes round through a cross gap (0.6 m) or an end; the gaps are too narrow (0.3 < 0.6).
  for (const Vec3& p : path) EXPECT_LT(p.z(), 2.2);
}

// Blockers (another drone parked on the way): the path along the aisle keeps every segment out
// of the sphere, goes round it (longer than the straight line), and still keeps the map's margin.
// A blocker holding an end is ignored; blockers that close the aisle's every way refuse the plan.
double segmentPointDistance(const Vec3& a, const Vec3& b, const Vec3& p) {
  const Vec3 ab = b - a;
  const double t = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
  return (a + t * ab - p).norm();
}

TEST(PathPlanner, BlockersArePlannedRound) {
  const World w = factory();
  const Vec3 a(4.0, 3.5, 1.5), b(14.0, 3.5, 1.5);
  PathSearchScratch scratch;
  std::vector<Vec3> path;
  PlanStats st;
  const std::vector<PathBlocker> one{{Vec3(9.0, 3.5, 1.5), 0.6}};
  ASSERT_TRUE(w.planner->plan(a, b, one, &scratch, &path, &st));
  expectSafePath(w, path, a, b);
  ASSERT_GT(path.size(), 2u);
  for (std::size_t k = 1; k < path.size(); ++k)
    EXPECT_GE(segmentPointDistance(path[k - 1], path[k], one[0].centre), 0.6) << "segment " << k;
  EXPECT_GT(st.length, 10.0 + 0.05);
  // At the goal: ignored (the straight line).
  ASSERT_TRUE(w.planner->plan(a, b, {{b, 0.6}}, &scratch, &path, &st));
  EXPECT_EQ(path.size(), 2u);
  // A wall of blockers across the aisle, from shelf to shelf and floor to ceiling: the way round
  // the row's end remains (longer), and with both aisles and the ends closed no way is left.
  std::vector<PathBlocker> wall;
  for (double z = 0.5; z <= 2.5; z += 0.25)
    for (double y = 2.4; y <= 4.6; y += 0.25) wall.push_back({Vec3(9.0, y, z), 0.3});
  ASSERT_TRUE(w.planner->plan(a, b, wall, &scratch, &path, &st));
  EXPECT_GT(st.length, 14.0);
  std::vector<PathBlocker> closed;
  for (double z = 0.0; z <= 3.0; z += 0.25)
    for (double y = 0.0; y <= 10.0; y += 0.25) closed.push_back({Vec3(9.0, y, z), 0.3});
  PointCheck why;
  EXPECT_FALSE(w.planner->plan(a, b, closed, &scratch, &path, &st, &why));
  EXPECT_TRUE(path.empty());
  EXPECT_EQ(why.fault, PointFault::kNotConnected);
}

TEST(PathPlanner, GoesOverAWallWhereTheVolumeAllows) {
  // A wall across a 10 x 4 x 4 m hall up to 2 m: the way is over it (3D).
  const World w = fromSpec(
      "resolution: 0.1\nbounds: {min: [0, 0, 0], max: [10, 4, 4]}\nshapes:\n"
      "  - {type: wall, from: [5, 0], to: [5, 4], thickness: 0.2, z: [0, 2]}\n",
      box(0.3, 0.3, 0.3, 9.7, 3.7, 3.7), 0.4);
  const Vec3 a(2, 2, 1), b(8, 2, 1);
  PathSearchScratch scratch;
  std::vector<Vec3> path;
  ASSERT_TRUE(w.planner->plan(a, b, &scratch, &path));
  expectSafePath(w, path, a, b);
  double top = 0.0;
  for (const Vec3& p : path) top = std::max(top, p.z());
  EXPECT_GT(top, 2.0 + 0.4);
}

TEST(PathPlanner, RealCorridorGeb079) {
  auto map = std::make_shared<OccupancyMap>(
      OccupancyMap::load(std::string(FLEETMPC_TEST_DATA_DIR) + "/maps/geb079.bt"));
  DistanceFieldSettings s;
  s.unknown = UnknownSpace::kFree;
  s.arena = box(-7, -2, -0.3, 12, 2, 2.8);
  const World w = makeWorld(map, s, box(-6.7, -1.7, 0.0, 11.7, 1.7, 2.5), 0.3);
  const Vec3 a(-5, 0, 1), b(9, 0, 1);
  PathSearchScratch scratch;
  std::vector<Vec3> path;
  PlanStats st;
  ASSERT_TRUE(w.planner->plan(a, b, &scratch, &path, &st));
  expectSafePath(w, path, a, b);
  EXPECT_LT(st.length, 14.0 * 1.2);
  // Again with the same scratch: the same path (the stamps reset the search, not the memory).
  std::vector<Vec3> again;
  ASSERT_TRUE(w.planner->plan(a, b, &scratch, &again));
  EXPECT_EQ(path, again);
}

TEST(PathTracker, CarrotMovesAlongThePathToTheGoal) {
  const World w = factory();
  const Vec3 a(9.0, 3.5, 1.5), b(9.0, 6.5, 1.5);
  PathSearchScratch scratch;
  std::vector<Vec3> path;
  ASSERT_TRUE(w.planner->plan(a, b, &scratch, &path));
  PathTracker t;
  t.setPath(path);
  // A drone that flies exactly to its carrot, 0.2 m a step: arrives, its straight flights clear.
  Vec3 p = a;
  double last = 0.0;
  for (int k = 0; k < 500 && (p - b).norm() > 1e-6; ++k) {
    const Vec3 c = t.carrot(p, 1.0, *w.planner, 0.5);
    EXPECT_FALSE(t.blocked());
    EXPECT_GE(w.planner->segmentClearance(p, c), 0.5 - 1e-9);
    EXPECT_GE(t.progress(), last);
    last = t.progress();
    const Vec3 d = c - p;
    p += d.norm() > 0.2 ? Vec3(0.2 * d.normalized()) : d;
  }
  EXPECT_LT((p - b).norm(), 1e-6);
}

// The right of way's wait point (StallReplan): in the factory's aisle, a drone at (8, 3.5, 1.5)
// meets one coming the other way along y = 3.5. The wait point is in the drone's free space, at
// the hold clearance, at least `away` off the other's path and the other drone, the nearest such
// point (no nearer cell of the grid qualifies), within the radius; with the radius too small for
// any, none.
TEST(PathPlanner, WaitPointIsOffTheOthersPathAndNearest) {
  const World w = factory();
  const Vec3 p(8.0, 3.5, 1.5), other(9.2, 3.5, 1.5);
  const std::vector<Vec3> line{Vec3(14.0, 3.5, 1.5), Vec3(4.0, 3.5, 1.5)};
  const double away = 0.8;
  Vec3 wait;
  ASSERT_TRUE(w.planner->waitPoint(p, line.data(), 2, other, away, 4.0, &wait));
  EXPECT_GE(segmentPointDistance(line[0], line[1], wait), away);
  EXPECT_GE((wait - other).norm(), away);
  EXPECT_GE(w.field->distance(wait), 0.5 + 0.1);  // keep_out + margin
  EXPECT_TRUE(w.planner->checkPoint(wait, &p).ok());
  // The nearest: 0.8 m off the line needs |dy| or |dz| of 0.8 m; nothing nearer than that.
  EXPECT_LT((wait - p).norm(), away + w.planner->cell() * 1.8);
  EXPECT_FALSE(w.planner->waitPoint(p, line.data(), 2, other, away, 0.5, &wait));
}

// StallReplan's right of way: two drones en route stalled on each other. The larger id yields
// after stalled_updates updates (kYield, the wait point off the other's path, the other as the
// blocker), the smaller never does; the yielder resumes (kResume) once the other's progress
// along its path is ahead_spacings pair keep-outs past the wait point, not before.
TEST(StallReplan, TheLargerIdWaitsOffTheOthersPathAndResumesWhenItIsBy) {
  const World w = factory();
  StallReplanSettings s;
  s.pair_keep_out = 0.5;
  StallReplan a(s), b(s);  // drone 1 at pa heading +x, drone 2 at pb heading -x
  const Vec3 pa(8.0, 3.5, 1.5), pb(8.9, 3.5, 1.5);
  const std::vector<Vec3> path_a{Vec3(4, 3.5, 1.5), Vec3(14, 3.5, 1.5)};
  const std::vector<Vec3> path_b{Vec3(14, 3.5, 1.5), Vec3(4, 3.5, 1.5)};
  std::vector<PathBlocker> blockers;
  Vec3 wait = Vec3::Zero();
  StallAction got_a = StallAction::kNone, got_b = StallAction::kNone;
  int yield_update = -1;
  for (int k = 0; k < s.stalled_updates + 2; ++k) {
    const double t = 10.0 + 0.1 * k;
    NearbyDrone to_a{2, pb, 0.0, false, nullptr, 0, path_b.data(), 2};
    NearbyDrone to_b{1, pa, 0.0, false, nullptr, 0, path_a.data(), 2};
    got_a = a.update(t, 0.0, 1, pa, 0.0, Vec3(14, 3.5, 1.5), Vec3(9.5, 3.5, 1.5), true, &to_a, 1,
                     &blockers, w.planner.get(), &wait);
    EXPECT_EQ(got_a, StallAction::kNone) << "the smaller id has the way";
    got_b = b.update(t, 0.0, 2, pb, 0.0, Vec3(4, 3.5, 1.5), Vec3(7.5, 3.5, 1.5), true, &to_b, 1,
                     &blockers, w.planner.get(), &wait);
    if (got_b == StallAction::kYield) {
      yield_update = k;
      break;
    }
  }
  ASSERT_EQ(yield_update, s.stalled_updates - 1);
  EXPECT_TRUE(b.yielding());
  ASSERT_EQ(blockers.size(), 1u);
  EXPECT_EQ(blockers[0].centre, pa);
  EXPECT_GE(segmentPointDistance(path_a[0], path_a[1], wait), b.waitAway());
  EXPECT_EQ(b.replans(), 1);
  // Drone 1 moves along its path; drone 2 waits until it is 2.5 keep-outs past the wait point.
  const double resume_x = wait.x() + s.ahead_spacings * s.pair_keep_out;
  for (double x = 8.0; x < 13.0; x += 0.1) {
    NearbyDrone to_b{1, Vec3(x, 3.5, 1.5), 1.0, false, nullptr, 0, path_a.data(), 2};
    const StallAction act = b.update(12.0 + x, 11.0, 2, wait, 0.0, Vec3(4, 3.5, 1.5), wait, true,
                                     &to_b, 1, &blockers, w.planner.get(), nullptr);
    if (x <= resume_x - 0.05) {
      ASSERT_EQ(act, StallAction::kNone) << "x " << x;
    } else if (act == StallAction::kResume) {
      EXPECT_LT(x, resume_x + 0.15);
      EXPECT_FALSE(b.yielding());
      return;
    }
  }
  FAIL() << "never resumed";
}

// A parked drone nearer than the pair keep-out and the margin (0.58 m ahead; 0.5 + 0.1) is
// still planned round: its blocker is cut to just short of the stalled drone, which the planner
// would otherwise drop as holding the path's start.
TEST(StallReplan, AParkedDroneNearerThanTheKeepOutIsStillABlocker) {
  const World w = factory();
  StallReplanSettings s;
  s.pair_keep_out = 0.5;
  ASSERT_GT(s.pair_keep_out + s.margin, 0.58);
  StallReplan r(s);
  const Vec3 p(8.0, 3.5, 1.5), parked(8.58, 3.5, 1.5), goal(14.0, 3.5, 1.5);
  std::vector<PathBlocker> blockers;
  StallAction got = StallAction::kNone;
  for (int k = 0; k < s.stalled_updates + 1 && got != StallAction::kRound; ++k) {
    NearbyDrone other{2, parked, 0.0, true, nullptr, 0, nullptr, 0};
    blockers.clear();
    got = r.update(10.0 + 0.1 * k, 0.0, 1, p, 0.0, goal, Vec3(9.0, 3.5, 1.5), true, &other, 1,
                   &blockers);
  }
  ASSERT_EQ(got, StallAction::kRound);
  ASSERT_EQ(blockers.size(), 1u);
  EXPECT_LT(blockers[0].radius, (parked - p).norm());
  EXPECT_GT(blockers[0].radius, s.pair_keep_out);
  // and the planned path keeps the blocker's radius from the parked drone
  PathSearchScratch scratch;
  std::vector<Vec3> path;
  ASSERT_TRUE(w.planner->plan(p, goal, blockers, &scratch, &path));
  double nearest = std::numeric_limits<double>::infinity();
  for (std::size_t i = 1; i < path.size(); ++i)
    nearest = std::min(nearest, segmentPointDistance(path[i - 1], path[i], parked));
  EXPECT_GE(nearest, blockers[0].radius - 1e-9);
}

}  // namespace
}  // namespace fleetmpc
