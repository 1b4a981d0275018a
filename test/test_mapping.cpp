// Mapping layer: loading OctoMap files (and every way they can be bad), the distance field against
// brute force, its gradient and the map cost against central differences, synthetic maps.
#include <gtest/gtest.h>
#include <octomap/ColorOcTree.h>
#include <octomap/OcTree.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <new>
#include <random>
#include <string>
#include <vector>

#include "fleetmpc/core/cmscgmres.hpp"
#include "fleetmpc/core/ocp.hpp"
#include "fleetmpc/core/solver_test_access.hpp"
#include "fleetmpc/core/velocity_drone_model.hpp"
#include "fleetmpc/mapping/distance_field.hpp"
#include "fleetmpc/mapping/map_avoidance_cost.hpp"
#include "fleetmpc/mapping/map_spec.hpp"
#include "fleetmpc/mapping/occupancy_map.hpp"

#include "allocation_counter.hpp"

using fleetmpc::test_support::g_allocations;

namespace fleetmpc {
namespace {

namespace fs = std::filesystem;

const std::string kMaps = std::string(FLEETMPC_TEST_DATA_DIR) + "/maps";
const std::string kSpecs = FLEETMPC_MAP_CONFIG_DIR;

/// A fresh directory per test under gtest's temp dir.
std::string scratchDir() {
  const auto* info = testing::UnitTest::GetInstance()->current_test_info();
  const fs::path dir = fs::path(testing::TempDir()) / "fleetmpc_mapping" /
                       (std::string(info->test_suite_name()) + "." + info->name());
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir.string();
}

std::string readBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

void writeBytes(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

/// Expects OccupancyMap::load(path) to throw a MapError naming the file and containing `fault`.
void expectMapError(const std::string& path, const std::string& fault) {
  try {
    OccupancyMap::load(path);
    ADD_FAILURE() << "no MapError for " << path << " (expected '" << fault << "')";
  } catch (const MapError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(path), std::string::npos) << "message does not name the file: " << msg;
    EXPECT_NE(msg.find(fault), std::string::npos) << "expected '" << fault << "' in: " << msg;
  }
}

/// Finest-voxel centres and leaf boxes of the occupied space, from OctoMap's metric API only (so
/// the brute force does not share the key arithmetic of the code under test).
struct OccupiedSet {
  std::vector<Vec3> centres;
  std::vector<Box3> boxes;
};

OccupiedSet occupiedSet(const OccupancyMap& map) {
  OccupiedSet s;
  const octomap::OcTree& t = map.tree();
  const double h = map.resolution();
  for (auto it = t.begin_leafs(), end = t.end_leafs(); it != end; ++it) {
    if (!t.isNodeOccupied(*it)) continue;
    const double size = it.getSize();
    const Vec3 c(it.getX(), it.getY(), it.getZ());
    s.boxes.push_back({c - Vec3::Constant(size / 2), c + Vec3::Constant(size / 2)});
    const int n = static_cast<int>(std::lround(size / h));
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j)
        for (int k = 0; k < n; ++k)
          s.centres.push_back(c - Vec3::Constant(size / 2) +
                              (Vec3(i, j, k) + Vec3::Constant(0.5)) * h);
  }
  return s;
}

double bruteCentres(const OccupiedSet& s, const Vec3& p) {
  double best = INFINITY;
  for (const Vec3& c : s.centres) best = std::min(best, (c - p).squaredNorm());
  return std::sqrt(best);
}

double bruteBoxes(const OccupiedSet& s, const Vec3& p) {
  double best = INFINITY;
  for (const Box3& b : s.boxes) {
    const Vec3 q = p.cwiseMax(b.min).cwiseMin(b.max);
    best = std::min(best, (q - p).squaredNorm());
  }
  return std::sqrt(best);
}

Vec3 uniformIn(const Box3& b, std::mt19937& rng) {
  Vec3 p;
  for (int a = 0; a < 3; ++a)
    p[a] = std::uniform_real_distribution<double>(b.min[a], b.max[a])(rng);
  return p;
}

/// A point away from grid-cell faces (the interpolant's gradient jumps there) by > 1e-3 cells.
bool awayFromCellFaces(const DistanceField& f, const Vec3& p) {
  for (int a = 0; a < 3; ++a) {
    const double u = (p[a] - f.volume().min[a]) / f.resolution();
    const double frac = u - std::floor(u);
    if (frac < 1e-3 || frac > 1 - 1e-3) return false;
  }
  return true;
}

MapSpec pillarSpec(double resolution) {
  MapSpec spec;
  spec.resolution = resolution;
  spec.bounds = {Vec3(-2, -2, 0), Vec3(2, 2, 2)};
  PillarShape p;
  p.radius = 0.3;
  p.z0 = 0;
  p.z1 = 2;
  spec.shapes.push_back(p);
  return spec;
}

/// Adds one AR.Drone per target to p, each tracking its target (unit state weights, 0.1 on the
/// inputs), and the fleet's map term over them; returns their position offsets.
std::vector<int> addTrackingDronesWithMap(OptimalControlProblem* p,
                                          std::shared_ptr<const DistanceField> field,
                                          const std::vector<Vec3>& targets) {
  std::vector<int> offsets;
  for (const Vec3& target : targets) {
    const auto& block = p->blocks()[p->addBlock(std::make_shared<VelocityDroneModel>())];
    auto tracking = std::make_shared<QuadraticTrackingCost>(
        block.x_offset, block.u_offset, Vec6::Constant(1.0), Vec4::Constant(0.1),
        Vec6::Constant(1.0), VelocityDroneModel::kPsi);
    Vec6 x_ref = Vec6::Zero();
    x_ref.head<3>() = target;
    tracking->setTarget(x_ref);
    p->addCost(tracking);
    offsets.push_back(block.x_offset);
  }
  p->addCost(std::make_shared<MapAvoidanceCost>(offsets, std::move(field), SigmoidParams{}));
  return offsets;
}

// ---------------------------------------------------------------------------------------------
// Loading real maps

TEST(OccupancyMap, LoadsRealBinaryMapWithItsRecordedStatistics) {
  // Given geb079.bt, whose statistics ../shared/maps/README.md records
  const OccupancyMap m = OccupancyMap::load(kMaps + "/geb079.bt");
  // Then resolution, occupied leaves and bounds match (bounds within one voxel)
  EXPECT_DOUBLE_EQ(m.resolution(), 0.08);
  EXPECT_EQ(m.occupiedLeafCount(), 143729u);
  EXPECT_GE(m.occupiedVoxelCount(), m.occupiedLeafCount());
  const Vec3 lo(-8, -7.5, -0.3), hi(31, 7.4, 2.8);
  EXPECT_LT((m.bounds().min - lo).cwiseAbs().maxCoeff(), 0.08 + 1e-9);
  EXPECT_LT((m.bounds().max - hi).cwiseAbs().maxCoeff(), 0.08 + 1e-9);
  EXPECT_GT(m.memoryBytes(), 0u);
}

TEST(OccupancyMap, FullFormatRoundTripKeepsTheTree) {
  // Given a made map written as .ot with AbstractOcTree::write
  const std::string dir = scratchDir();
  const OccupancyMap made = makeMap(pillarSpec(0.1), "pillar");
  ASSERT_TRUE(made.tree().write(dir + "/pillar.ot"));
  // When it is loaded back
  const OccupancyMap back = OccupancyMap::load(dir + "/pillar.ot");
  // Then the counts and bounds are the same
  EXPECT_EQ(back.leafCount(), made.leafCount());
  EXPECT_EQ(back.occupiedVoxelCount(), made.occupiedVoxelCount());
  EXPECT_EQ(back.bounds().min, made.bounds().min);
  EXPECT_EQ(back.occupancyAt(Vec3(0, 0, 1)), Occupancy::kOccupied);
}

// ---------------------------------------------------------------------------------------------
// Bad maps: each a MapError naming the file and the fault

TEST(OccupancyMapErrors, MissingFile) {
  expectMapError(scratchDir() + "/nothing_here.bt", "file not found");
}

TEST(OccupancyMapErrors, Directory) {
  const std::string dir = scratchDir() + "/folder.bt";
  fs::create_directories(dir);
  expectMapError(dir, "is a directory");
}

TEST(OccupancyMapErrors, UnreadableFile) {
  // Given a good map without read permission
  const std::string path = scratchDir() + "/locked.bt";
  fs::copy_file(kMaps + "/power_plant.bt", path);
  ASSERT_EQ(::chmod(path.c_str(), 0), 0);
  if (::geteuid() != 0) {
    expectMapError(path, "cannot be opened for reading (Permission denied)");
    return;
  }
  // root reads anything: load as 'nobody' in a child process and report through a pipe.
  int fds[2];
  ASSERT_EQ(::pipe(fds), 0);
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    ::close(fds[0]);
    std::string msg = "no MapError";
    if (::setgid(65534) != 0 || ::setuid(65534) != 0) {
      msg = "setuid failed";
    } else {
      try {
        OccupancyMap::load(path);
      } catch (const MapError& e) {
        msg = e.what();
      }
    }
    const ssize_t written = ::write(fds[1], msg.data(), msg.size());
    ::_exit(written == static_cast<ssize_t>(msg.size()) ? 0 : 1);
  }
  ::close(fds[1]);
  std::string msg;
  char buf[512];
  for (ssize_t n; (n = ::read(fds[0], buf, sizeof buf)) > 0;) msg.append(buf, n);
  ::close(fds[0]);
  int status = 0;
  ::waitpid(pid, &status, 0);
  if (msg == "setuid failed") GTEST_SKIP() << "cannot drop root privileges here";
  EXPECT_NE(msg.find(path), std::string::npos) << msg;
  EXPECT_NE(msg.find("cannot be opened for reading (Permission denied)"), std::string::npos) << msg;
}

TEST(OccupancyMapErrors, EmptyFile) {
  const std::string path = scratchDir() + "/empty.bt";
  writeBytes(path, "");
  expectMapError(path, "file is empty");
}

TEST(OccupancyMapErrors, TruncatedInsideTheNodeData) {
  const std::string path = scratchDir() + "/half.bt";
  const std::string bytes = readBytes(kMaps + "/power_plant.bt");
  writeBytes(path, bytes.substr(0, bytes.size() / 2));
  expectMapError(path, "truncated: the node data ends at byte");
}

TEST(OccupancyMapErrors, TruncatedInsideTheHeader) {
  const std::string path = scratchDir() + "/header_only.bt";
  writeBytes(path, readBytes(kMaps + "/power_plant.bt").substr(0, 100));
  expectMapError(path, "truncated: the header ends before its 'data' line");
}

TEST(OccupancyMapErrors, TruncatedFullFormat) {
  const std::string dir = scratchDir();
  ASSERT_TRUE(makeMap(pillarSpec(0.1), "pillar").tree().write(dir + "/full.ot"));
  const std::string bytes = readBytes(dir + "/full.ot");
  writeBytes(dir + "/cut.ot", bytes.substr(0, bytes.size() - 7));
  expectMapError(dir + "/cut.ot", "truncated: the node data ends at byte");
}

TEST(OccupancyMapErrors, RandomBytes) {
  const std::string dir = scratchDir();
  std::mt19937 rng(7);
  std::string bytes(4096, '\0');
  for (char& c : bytes) c = static_cast<char>(rng() & 0xff);
  writeBytes(dir + "/noise.bt", bytes);
  writeBytes(dir + "/noise.ot", bytes);
  expectMapError(dir + "/noise.bt", "not an OctoMap file");
  expectMapError(dir + "/noise.ot", "not an OctoMap file");
}

TEST(OccupancyMapErrors, GarbageAfterAValidHeaderDoesNotRecurseForever) {
  // All-ones bytes say "every child has children" at every level: OctoMap would recurse without
  // bound. The checker stops at the tree depth.
  const std::string path = scratchDir() + "/deep.bt";
  const std::string header =
      "# Octomap OcTree binary file\nid OcTree\nsize 100000\nres 0.1\ndata\n";
  writeBytes(path, header + std::string(200000, '\xff'));
  expectMapError(path, "nest deeper than the tree depth");
}

TEST(OccupancyMapErrors, NodeCountDisagreesWithHeader) {
  const std::string path = scratchDir() + "/size.bt";
  std::string bytes = readBytes(kMaps + "/power_plant.bt");
  const std::size_t at = bytes.find("size 377475");
  ASSERT_NE(at, std::string::npos);
  bytes.replace(at, 11, "size 377476");
  writeBytes(path, bytes);
  expectMapError(path, "the header declares 377476 nodes but the data holds 377475");
}

TEST(OccupancyMapErrors, BadResolutionInHeader) {
  const std::string path = scratchDir() + "/res.bt";
  std::string bytes = readBytes(kMaps + "/power_plant.bt");
  const std::size_t at = bytes.find("res 0.25");
  ASSERT_NE(at, std::string::npos);
  bytes.replace(at, 8, "res -0.2");
  writeBytes(path, bytes);
  expectMapError(path, "resolution '-0.2' is not a positive number");
}

// The security issue's accepted map files: a tree id that is not OcTree (binary and full
// format), a resolution of 1 um or 1000 km.
TEST(OccupancyMapErrors, TreeTypeMustBeOcTree) {
  const std::string dir = scratchDir();
  std::string bytes = readBytes(kMaps + "/power_plant.bt");
  const std::size_t at = bytes.find("id OcTree");
  ASSERT_NE(at, std::string::npos);
  bytes.replace(at, 9, "id NotATree");
  writeBytes(dir + "/type.bt", bytes);
  expectMapError(dir + "/type.bt", "unsupported octree type 'NotATree'");
  ASSERT_TRUE(makeMap(pillarSpec(0.1), "pillar").tree().write(dir + "/full.ot"));
  std::string full = readBytes(dir + "/full.ot");
  const std::size_t id = full.find("id OcTree");
  ASSERT_NE(id, std::string::npos);
  full.replace(id, 9, "id ColorOcTree");
  writeBytes(dir + "/color.ot", full);
  expectMapError(dir + "/color.ot", "unsupported octree type 'ColorOcTree'");
}

TEST(OccupancyMapErrors, ResolutionOutsideOneMillimetreToTenMetres) {
  for (const char* res : {"1e-6", "1e6"}) {
    const std::string path = scratchDir() + "/res_range.bt";
    std::string bytes = readBytes(kMaps + "/power_plant.bt");
    const std::size_t at = bytes.find("res 0.25");
    ASSERT_NE(at, std::string::npos);
    bytes.replace(at, 8, std::string("res ") + res);
    writeBytes(path, bytes);
    expectMapError(path, std::string("resolution must be in [0.001, 10] m, got ") + res);
  }
}

TEST(OccupancyMapErrors, BinaryFileNamedOt) {
  const std::string path = scratchDir() + "/renamed.ot";
  fs::copy_file(kMaps + "/power_plant.bt", path);
  expectMapError(path, "the content is an OctoMap binary (.bt) file but the name ends in .ot");
}

TEST(OccupancyMapErrors, FullFileNamedBt) {
  const std::string dir = scratchDir();
  ASSERT_TRUE(makeMap(pillarSpec(0.1), "pillar").tree().write(dir + "/full.ot"));
  fs::rename(dir + "/full.ot", dir + "/renamed.bt");
  expectMapError(dir + "/renamed.bt",
                 "the content is an OctoMap full (.ot) file but the name ends in .bt");
}

TEST(OccupancyMapErrors, UnsupportedExtension) {
  const std::string path = scratchDir() + "/map.pcd";
  fs::copy_file(kMaps + "/power_plant.bt", path);
  expectMapError(path, "unsupported extension '.pcd'");
}

TEST(OccupancyMapErrors, FullFileOfAnotherTreeType) {
  const std::string path = scratchDir() + "/color.ot";
  octomap::ColorOcTree color(0.1);
  color.updateNode(octomap::point3d(0.5f, 0.5f, 0.5f), true);
  ASSERT_TRUE(color.write(path));
  expectMapError(path, "unsupported octree type 'ColorOcTree'");
}

TEST(OccupancyMapErrors, MapWithoutOccupiedVoxels) {
  // Given a well-formed .bt whose every leaf is free
  const std::string path = scratchDir() + "/all_free.bt";
  octomap::OcTree tree(0.1);
  for (int i = 0; i < 20; ++i) tree.updateNode(octomap::point3d(0.1f * i, 0.f, 0.f), false);
  ASSERT_TRUE(tree.writeBinary(path));
  expectMapError(path, "map has no occupied voxels");
}

TEST(OccupancyMapErrors, FlightVolumeOutsideTheMap) {
  // Given a good map and an arena that does not overlap it
  const std::string path = kMaps + "/power_plant.bt";
  const OccupancyMap m = OccupancyMap::load(path);
  DistanceFieldSettings s;
  s.arena = Box3{Vec3(100, 100, 0), Vec3(110, 110, 5)};
  try {
    DistanceField f(m, s);
    ADD_FAILURE() << "no MapError";
  } catch (const MapError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(path), std::string::npos) << msg;
    EXPECT_NE(msg.find("flight volume [100, 100, 0] .. [110, 110, 5] lies outside the map bounds"),
              std::string::npos)
        << msg;
  }
}

TEST(OccupancyMapErrors, FlightVolumeNeedingTooManyCells) {
  const OccupancyMap m = OccupancyMap::load(kMaps + "/power_plant.bt");
  DistanceFieldSettings s;
  s.max_cells = 1000;
  EXPECT_THROW(DistanceField(m, s), MapError);
}

// ---------------------------------------------------------------------------------------------
// Distance field

TEST(DistanceFieldSettings, ValidatesEachField) {
  DistanceFieldSettings s;
  EXPECT_NO_THROW(s.validate());
  s.arena = Box3{Vec3(0, 0, 0), Vec3(1, 1, 1)};
  EXPECT_NO_THROW(s.validate());
  s.arena = Box3{Vec3(0, 0, 0), Vec3(1, -1, 1)};
  EXPECT_THROW(s.validate(), std::invalid_argument);
  s.arena.reset();
  s.max_distance = 0.0;
  EXPECT_THROW(s.validate(), std::invalid_argument);
  s.max_distance = NAN;
  EXPECT_THROW(s.validate(), std::invalid_argument);
  s.max_distance = 2.0;
  s.max_cells = 3;
  EXPECT_THROW(s.validate(), std::invalid_argument);
}

/// Compares a field (built with unknown = free) against brute force over the occupied voxels.
/// Error bounds: node values are exact. Trilinear interpolation of the 1-Lipschitz distance errs
/// by at most half a cell wherever the nearest occupied centre is a voxel or more away (the worst
/// case is a planar ridge between two obstacles in mid-cell, across an axis). Closer than that,
/// between the voxel centres of the obstacle's own surface, the interpolant can read up to
/// sqrt(3)/2 cell low (a voxel corner shared by occupied voxels reads 0): the safe side, and
/// there it is still within half a voxel of the distance to the occupied boxes.
void expectMatchesBruteForce(const OccupancyMap& m, const DistanceField& f, int samples,
                             unsigned seed) {
  const OccupiedSet occ = occupiedSet(m);
  const double h = m.resolution(), dmax = f.maxDistance();
  std::mt19937 rng(seed);
  int compared = 0, near = 0;
  double worst = 0.0;
  for (int n = 0; n < samples; ++n) {
    // Half the points uniform in the volume, half near an occupied voxel (where it matters).
    Vec3 p = uniformIn(f.requestedVolume(), rng);
    if (n % 2) {
      const Vec3& c = occ.centres[rng() % occ.centres.size()];
      p = c +
          Vec3::NullaryExpr([&] { return std::uniform_real_distribution<double>(-1.5, 1.5)(rng); });
      if (!f.requestedVolume().contains(p)) continue;
    }
    const double field = f.distance(p), exact = bruteCentres(occ, p), box = bruteBoxes(occ, p);
    if (exact >= dmax - std::sqrt(3.0) * h) {  // saturated: only never far below the truth
      EXPECT_GE(field, std::min(exact, dmax) - 0.5 * h - 1e-5) << "at " << p.transpose();
      continue;
    }
    // Against the leaf boxes: centres lie inside them, at most half a diagonal from the surface.
    EXPECT_GE(field, box - 0.5 * h - 1e-5) << "at " << p.transpose();
    EXPECT_LE(field, box + (0.5 * std::sqrt(3.0) + 0.5) * h + 1e-5) << "at " << p.transpose();
    if (exact >= h) {
      ++compared;
      worst = std::max(worst, std::abs(field - exact));
      EXPECT_NEAR(field, exact, 0.5 * h + 1e-5) << "at " << p.transpose();
    } else {
      ++near;
      EXPECT_LE(field, exact + 0.5 * h + 1e-5) << "at " << p.transpose();
      EXPECT_GE(field, exact - 0.5 * std::sqrt(3.0) * h - 1e-5) << "at " << p.transpose();
    }
  }
  EXPECT_GT(compared, samples / 4);
  std::printf(
      "[          ] %d points a voxel or more from obstacles, worst error %.4f m = %.2f "
      "voxel; %d points nearer\n",
      compared, worst, worst / h, near);
}

TEST(DistanceField, MatchesBruteForceOnThePowerPlant) {
  // Given the power plant (0.25 m voxels, pruned leaves) and a 20 m x 20 m x 15 m volume of it
  const OccupancyMap m = OccupancyMap::load(kMaps + "/power_plant.bt");
  DistanceFieldSettings s;
  s.unknown = UnknownSpace::kFree;  // brute force below is over occupied voxels only
  s.arena = Box3{Vec3(0, -20, 0), Vec3(20, 0, 15)};
  const DistanceField f(m, s);
  // Then the field is within half a voxel of the distance to the nearest occupied voxel centre
  expectMatchesBruteForce(m, f, 1000, 11);
}

TEST(DistanceField, MatchesBruteForceOnTheCorridor) {
  const OccupancyMap m = OccupancyMap::load(kMaps + "/geb079.bt");
  DistanceFieldSettings s;
  s.unknown = UnknownSpace::kFree;
  s.arena = Box3{Vec3(-2, -4, -0.3), Vec3(8, 4, 2.8)};
  const DistanceField f(m, s);
  expectMatchesBruteForce(m, f, 600, 12);
}

TEST(DistanceField, DynamicEdt3dAgreesWithTheExactTransform) {
  // Given both transforms over the same volume of the power plant, unknown space occupied
  const OccupancyMap m = OccupancyMap::load(kMaps + "/power_plant.bt");
  DistanceFieldSettings s;
  s.arena = Box3{Vec3(0, -20, 0), Vec3(20, 0, 15)};
  const DistanceField exact(m, s);
  s.method = EdtMethod::kDynamicEdt3d;
  const DistanceField dyn(m, s);
  ASSERT_EQ(dyn.dims(), exact.dims());
  // Then they agree to within a voxel (DynamicEDT3D's brushfire is not exact everywhere), and
  // the exact one is never larger by more than rounding.
  std::mt19937 rng(5);
  double worst = 0.0;
  for (int n = 0; n < 2000; ++n) {
    const Vec3 p = uniformIn(exact.volume(), rng);
    const double de = exact.distance(p), dd = dyn.distance(p);
    worst = std::max(worst, std::abs(de - dd));
    EXPECT_NEAR(de, dd, m.resolution()) << "at " << p.transpose();
  }
  std::printf("[          ] largest difference %.4f m\n", worst);
}

TEST(DistanceField, UnknownSpaceCountsAsOccupiedByDefault) {
  // Given a 4 m cube of free space with one occupied voxel and an unobserved 1 m block inside
  const double h = 0.1;
  auto tree = std::make_unique<octomap::OcTree>(h);
  const float free = tree->getClampingThresMinLog(), occ = tree->getClampingThresMaxLog();
  std::vector<Vec3> unknown_centres;
  const Vec3 obstacle(1.05, 1.05, 1.05);
  for (int i = 0; i < 40; ++i)
    for (int j = 0; j < 40; ++j)
      for (int k = 0; k < 40; ++k) {
        const Vec3 c = (Vec3(i, j, k) + Vec3::Constant(0.5)) * h;
        if (c.x() > 2.5 && c.x() < 3.5 && c.y() > 2.5 && c.y() < 3.5 && c.z() > 0.5 &&
            c.z() < 1.5) {
          unknown_centres.push_back(c);
          continue;
        }
        tree->setNodeValue(octomap::point3d(c.x(), c.y(), c.z()),
                           (c - obstacle).norm() < 1e-6 ? occ : free, true);
      }
  tree->updateInnerOccupancy();
  const OccupancyMap m(std::move(tree), "in-memory cube");
  ASSERT_EQ(m.occupiedVoxelCount(), 1u);
  DistanceFieldSettings s;
  s.max_distance = 2.0;
  const DistanceField f(m, s);
  EXPECT_EQ(f.unknownSpace(), UnknownSpace::kOccupied);
  // Then the distance is to the nearest of: the occupied voxel, the unknown block, and the
  // unknown space beyond the map (whose nearest centres lie half a voxel outside its faces)
  std::mt19937 rng(3);
  for (int n = 0; n < 300; ++n) {
    const Vec3 p = uniformIn(m.bounds(), rng);
    double best = (p - obstacle).norm();
    for (const Vec3& c : unknown_centres) best = std::min(best, (p - c).norm());
    for (int a = 0; a < 3; ++a) {
      best = std::min({best, p[a] - (m.bounds().min[a] - h / 2), m.bounds().max[a] + h / 2 - p[a]});
    }
    // (Within a voxel of an obstacle the interpolant may read low by sqrt(3)/2 h, see above.)
    const double expected = std::min(best, s.max_distance), got = f.distance(p);
    EXPECT_LE(got, expected + 0.5 * h + 1e-5) << "at " << p.transpose();
    EXPECT_GE(got, expected - (best >= h ? 0.5 : 0.5 * std::sqrt(3.0)) * h - 1e-5)
        << "at " << p.transpose();
  }
  // And with unknown = free, the unknown block and the outside do not count
  s.unknown = UnknownSpace::kFree;
  const DistanceField g(m, s);
  EXPECT_NEAR(g.distance(Vec3(3, 3, 1)), std::min((Vec3(3, 3, 1) - obstacle).norm(), 2.0), 0.05);
  EXPECT_NEAR(f.distance(Vec3(3, 3, 1)), 0.0, 0.05);
}

/// The power plant's field over a 20 m x 20 m x 15 m arena (the gradient and batch tests).
DistanceField powerPlantArenaField() {
  const OccupancyMap m = OccupancyMap::load(kMaps + "/power_plant.bt");
  DistanceFieldSettings s;
  s.arena = Box3{Vec3(0, -20, 0), Vec3(20, 0, 15)};
  return DistanceField(m, s);
}

Box3 grownBy(Box3 b, double margin) {
  b.min -= Vec3::Constant(margin);
  b.max += Vec3::Constant(margin);
  return b;
}

TEST(DistanceField, GradientMatchesCentralDifferencesInsideAndOutsideTheVolume) {
  const DistanceField f = powerPlantArenaField();
  std::mt19937 rng(9);
  const Box3 around = grownBy(f.volume(), 1.0);  // also 1 m outside, where the lower bound applies
  // Central differences of the piecewise-trilinear interpolant with step 1e-6 are exact up to
  // rounding (~1e-9 / 1e-6 on values of a few metres stored as float): 1e-5 absolute.
  constexpr double kStep = 1e-6;
  int checked = 0;
  for (int n = 0; n < 400; ++n) {
    const Vec3 p = uniformIn(around, rng);
    if (!awayFromCellFaces(f, p)) continue;
    const Vec3 c = p.cwiseMax(f.volume().min).cwiseMin(f.volume().max);
    if ((p - c).cwiseAbs().maxCoeff() > 0 && (p - c).cwiseAbs().maxCoeff() < 1e-4) continue;
    Vec3 g;
    const double d = f.distanceAndGradient(p, &g);
    EXPECT_DOUBLE_EQ(d, f.distance(p));
    if (d == 0.0) continue;  // floor of the outside lower bound
    for (int a = 0; a < 3; ++a) {
      Vec3 pp = p, pm = p;
      pp[a] += kStep;
      pm[a] -= kStep;
      EXPECT_NEAR(g[a], (f.distance(pp) - f.distance(pm)) / (2 * kStep), 1e-5)
          << "axis " << a << " at " << p.transpose();
    }
    ++checked;
  }
  EXPECT_GT(checked, 200);
}

TEST(DistanceField, OutsideTheVolumeIsALowerBoundAndContinuous) {
  // Given a field clipped to a box of the power plant, and brute force over all occupied voxels
  const OccupancyMap m = OccupancyMap::load(kMaps + "/power_plant.bt");
  DistanceFieldSettings s;
  s.unknown = UnknownSpace::kFree;
  s.arena = Box3{Vec3(5, -15, 2), Vec3(15, -5, 10)};
  const DistanceField f(m, s);
  const OccupiedSet occ = occupiedSet(m);
  std::mt19937 rng(4);
  for (int n = 0; n < 200; ++n) {
    Box3 around = f.volume();
    around.min -= Vec3::Constant(3.0);
    around.max += Vec3::Constant(3.0);
    const Vec3 p = uniformIn(around, rng);
    if (f.volume().contains(p)) continue;
    // Then the field never exceeds the true distance outside (up to interpolation error)
    EXPECT_LE(f.distance(p),
              std::min(bruteCentres(occ, p), f.maxDistance()) + 0.5 * m.resolution() + 1e-5)
        << "at " << p.transpose();
  }
  // And it is continuous across the volume's faces
  for (int n = 0; n < 50; ++n) {
    Vec3 c = uniformIn(f.volume(), rng);
    const int axis = n % 3;
    c[axis] = f.volume().max[axis];
    Vec3 out = c;
    out[axis] += 1e-7;
    EXPECT_NEAR(f.distance(out), f.distance(c), 2e-7);
  }
}

TEST(DistanceField, NonFiniteQueryGivesNaNNotACrash) {
  const OccupancyMap m = makeMap(pillarSpec(0.1), "pillar");
  const DistanceField f(m);
  EXPECT_TRUE(std::isnan(f.distance(Vec3(NAN, 0, 1))));
  Vec3 g;
  EXPECT_TRUE(std::isnan(f.distanceAndGradient(Vec3(0, NAN, 1), &g)));
}

TEST(DistanceField, BatchQueryEqualsTheScalarOnePointByPoint) {
  // Given points inside the volume, a few outside it and a NaN, in batches of every length 1..11
  // (so groups of four, short last groups, and groups that mix inside and outside points)
  const DistanceField f = powerPlantArenaField();
  std::mt19937 rng(12);
  const Box3 around = grownBy(f.volume(), 0.5);
  for (int n = 1; n <= 11; ++n) {
    for (int trial = 0; trial < 20; ++trial) {
      double x[11], y[11], z[11], d[11], gx[11], gy[11], gz[11];
      for (int k = 0; k < n; ++k) {
        const Vec3 p = uniformIn(trial % 2 ? around : f.volume(), rng);
        x[k] = p.x();
        y[k] = p.y();
        z[k] = p.z();
      }
      if (trial == 7) y[n / 2] = NAN;
      std::fill(d, d + 11, -1.0);
      f.distanceAndGradientBatch(x, y, z, n, d, gx, gy, gz);
      // Then every point gets what distanceAndGradient gives it (to FMA rounding), NaN for NaN,
      // and nothing past n is written
      for (int k = 0; k < n; ++k) {
        Vec3 g;
        const double expected = f.distanceAndGradient(Vec3(x[k], y[k], z[k]), &g);
        if (std::isnan(expected)) {
          EXPECT_TRUE(std::isnan(d[k]));
          continue;
        }
        EXPECT_NEAR(d[k], expected, 1e-12) << "point " << k << " of " << n;
        EXPECT_NEAR(gx[k], g.x(), 1e-10);
        EXPECT_NEAR(gy[k], g.y(), 1e-10);
        EXPECT_NEAR(gz[k], g.z(), 1e-10);
      }
      for (int k = n; k < 11; ++k) EXPECT_EQ(d[k], -1.0);
    }
  }
}

TEST(DistanceField, MadePillarGivesTheAnalyticDistanceToItsSurface) {
  // Given a made pillar of radius 0.3 m on (0, 0), 0.05 m voxels, unknown space free
  const MapSpec spec = pillarSpec(0.05);
  const OccupancyMap m = makeMap(spec, "pillar");
  DistanceFieldSettings s;
  s.unknown = UnknownSpace::kFree;
  const DistanceField f(m, s);
  // Then at mid height the distance is |(x, y)| - r to within a voxel
  std::mt19937 rng(8);
  for (int n = 0; n < 300; ++n) {
    const Vec3 p(std::uniform_real_distribution<double>(-1.9, 1.9)(rng),
                 std::uniform_real_distribution<double>(-1.9, 1.9)(rng),
                 std::uniform_real_distribution<double>(0.5, 1.5)(rng));
    const double expected = std::max(0.0, std::hypot(p.x(), p.y()) - 0.3);
    EXPECT_NEAR(f.distance(p), std::min(expected, s.max_distance), spec.resolution)
        << "at " << p.transpose();
  }
}

// ---------------------------------------------------------------------------------------------
// Map cost

TEST(MapAvoidanceCost, RequiredFieldDistanceMakesTheTermNegligible) {
  const SigmoidParams paper;  // a = 6, b = 3, d = 1
  const double r = requiredFieldDistance(paper);
  EXPECT_NEAR(r, 2.28, 0.01);
  double v, dv;
  sigmoidOfSquaredDistance(paper, r * r, &v, &dv);
  EXPECT_LE(v, 1e-9 * 1.000001);
  EXPECT_LE(std::abs(2 * r * dv), 1e-9 * 1.000001);  // |grad| = 2 r |dJ/dr2|
}

TEST(MapAvoidanceCost, RejectsAFieldThatSaturatesTooEarly) {
  const OccupancyMap m = makeMap(pillarSpec(0.1), "pillar");
  DistanceFieldSettings s;
  s.max_distance = 1.5;
  const auto field = std::make_shared<const DistanceField>(m, s);
  EXPECT_THROW(MapAvoidanceCost(0, field, SigmoidParams{}), std::invalid_argument);
  SigmoidParams tight;
  tight.d = 0.5;
  tight.a = 20;
  EXPECT_NO_THROW(MapAvoidanceCost(0, field, tight));
  EXPECT_THROW(MapAvoidanceCost(-1, field, tight), std::invalid_argument);
  EXPECT_THROW(MapAvoidanceCost(0, nullptr, tight), std::invalid_argument);
  const MapAvoidanceCost second_drone(6, field, tight);  // reads x[6, 9)
  EXPECT_NO_THROW(second_drone.checkSizes(12, 8));
  EXPECT_THROW(second_drone.checkSizes(8, 8), std::invalid_argument);
}

TEST(MapAvoidanceCost, ValueAndGradientMatchCentralDifferences) {
  // Given the second drone of a two-drone stack near the made pillar
  const OccupancyMap m = makeMap(pillarSpec(0.05), "pillar");
  const auto field = std::make_shared<const DistanceField>(m);
  const MapAvoidanceCost cost(6, field, SigmoidParams{});
  std::mt19937 rng(2);
  const Vec u = Vec::Zero(8);
  int checked = 0;
  for (int n = 0; n < 100; ++n) {
    Vec x = Vec::Random(12);
    x.segment<3>(6) = uniformIn(Box3{Vec3(-2, -2, 0.2), Vec3(2, 2, 1.8)}, rng);
    if (!awayFromCellFaces(*field, x.segment<3>(6))) continue;
    // Then the value is the sigmoid of the field's distance
    double v, dv;
    const double d = field->distance(x.segment<3>(6));
    sigmoidOfSquaredDistance(SigmoidParams{}, d * d, &v, &dv);
    EXPECT_DOUBLE_EQ(cost.value(0, x, u), v);
    // And the gradient (only in the drone's position entries) matches central differences
    Vec gx = Vec::Zero(12), gu = Vec::Zero(8);
    cost.addGradient(0, x, u, gx, gu);
    EXPECT_EQ(gu.norm(), 0.0);
    constexpr double kStep = 1e-6;
    for (int i = 0; i < 12; ++i) {
      Vec xp = x, xm = x;
      xp[i] += kStep;
      xm[i] -= kStep;
      const double numeric = (cost.value(0, xp, u) - cost.value(0, xm, u)) / (2 * kStep);
      EXPECT_NEAR(gx[i], numeric, 1e-6 * std::max(1.0, std::abs(numeric))) << "entry " << i;
    }
    ++checked;
  }
  EXPECT_GT(checked, 80);
}

TEST(MapAvoidanceCost, FleetTermIsTheSumOfTheDronesTerms) {
  // Given 9 drones (two groups of four and one more) of a stacked state near the made pillar,
  // some beyond the cut-off, one term over all of them and one term per drone
  const OccupancyMap m = makeMap(pillarSpec(0.05), "pillar");
  DistanceFieldSettings free_outside;
  free_outside.unknown = UnknownSpace::kFree;  // only the pillar is an obstacle
  const auto field = std::make_shared<const DistanceField>(m, free_outside);
  SigmoidParams sharp;  // cut off at 1.28 m
  sharp.a = 20;
  sharp.d = 0.5;
  constexpr int kDrones = 9, kNx = 6 * kDrones;
  std::vector<int> offsets;
  for (int i = 0; i < kDrones; ++i) offsets.push_back(6 * i);
  std::reverse(offsets.begin(), offsets.end());  // any order of blocks
  const MapAvoidanceCost fleet(offsets, field, sharp);
  std::mt19937 rng(5);
  const Vec u = Vec::Zero(4 * kDrones);
  for (int trial = 0; trial < 30; ++trial) {
    Vec x = Vec::Random(kNx);
    for (int i = 0; i < kDrones; ++i) {
      x.segment<3>(6 * i) = uniformIn(Box3{Vec3(-1.9, -1.9, 0.2), Vec3(1.9, 1.9, 1.8)}, rng);
    }
    x.segment<3>(0) = Vec3(1.5, 1.5, 1.0);  // 1.8 m from the pillar's surface: past the cut-off
    // Then value and gradient are the sums of the single-drone terms'
    double sum = 0.0;
    Vec expected = Vec::Zero(kNx), gu = Vec::Zero(4 * kDrones);
    for (int off : offsets) {
      const MapAvoidanceCost one(off, field, sharp);
      sum += one.value(0, x, u);
      one.addGradient(0, x, u, expected, gu);
    }
    EXPECT_NEAR(fleet.value(0, x, u), sum, 1e-12 * std::max(1.0, sum));
    Vec g = Vec::Zero(kNx);
    fleet.addGradient(0, x, u, g, gu);
    EXPECT_EQ(gu.norm(), 0.0);
    EXPECT_LT((g - expected).lpNorm<Eigen::Infinity>(), 1e-9 * std::max(1.0, expected.norm()))
        << "trial " << trial;
    EXPECT_EQ(g.segment<3>(0).norm(), 0.0);  // the drone past the cut-off
    // And the gradient matches central differences of the fleet term's value
    for (int i = 0; i < kNx; i += 5) {
      Vec xp = x, xm = x;
      xp[i] += 1e-6;
      xm[i] -= 1e-6;
      const double numeric = (fleet.value(0, xp, u) - fleet.value(0, xm, u)) / 2e-6;
      EXPECT_NEAR(g[i], numeric, 1e-5 * std::max(1.0, std::abs(numeric))) << "entry " << i;
    }
  }
  EXPECT_THROW(MapAvoidanceCost(std::vector<int>{}, field, SigmoidParams{}), std::invalid_argument);
  EXPECT_THROW(MapAvoidanceCost(std::vector<int>{0, -6}, field, SigmoidParams{}),
               std::invalid_argument);
  EXPECT_NO_THROW(fleet.checkSizes(6 * (kDrones - 1) + 3, 4 * kDrones));  // the last position
  EXPECT_THROW(fleet.checkSizes(6 * (kDrones - 1) + 2, 4 * kDrones), std::invalid_argument);
}

TEST(MapAvoidanceCost, StagesAtOnceGiveWhatTheStagesGiveOneByOne) {
  // Given a problem of three drones with tracking and the map term over them, and a horizon of
  // 7 stages (21 points: five groups of four and one more) near the made pillar
  const OccupancyMap m = makeMap(pillarSpec(0.05), "pillar");
  const auto field = std::make_shared<const DistanceField>(m);
  OptimalControlProblem p;
  const std::vector<int> offsets =
      addTrackingDronesWithMap(&p, field, {Vec3::Zero(), Vec3::Zero(), Vec3::Zero()});
  ASSERT_TRUE(p.hasStageBatchedTerms());
  constexpr int kStages = 7;
  const int nx = p.nx(), nu = p.nu();
  std::mt19937 rng(8);
  Vec xs(kStages * nx), us = Vec::Random(kStages * nu), lambda = Vec::Random(nx);
  for (int k = 0; k < kStages; ++k) {
    xs.segment(k * nx, nx) = Vec::Random(nx);
    for (int off : offsets) {
      xs.segment<3>(k * nx + off) =
          uniformIn(Box3{Vec3(-1.5, -1.5, 0.3), Vec3(1.5, 1.5, 1.7)}, rng);
    }
  }
  // When the map term's gradients come from one call over the stages
  Vec batched(kStages * nx);
  p.stageBatchedGradients(0.0, 0.1, xs.data(), kStages, batched.data());
  for (int k = 0; k < kStages; ++k) {
    // Then H_x and H_u of every stage are those of the stage evaluated on its own
    using SG = OptimalControlProblem::StateGradient;
    Vec hx1(nx), hu1(nu), hx2(nx), hu2(nu);
    p.hamiltonianGradientKernel(0.1 * k, xs.data() + k * nx, us.data() + k * nu, lambda.data(),
                                hx1.data(), hu1.data(), nullptr, SG::kFull);
    p.hamiltonianGradientKernel(0.1 * k, xs.data() + k * nx, us.data() + k * nu, lambda.data(),
                                hx2.data(), hu2.data(), nullptr, SG::kExceptStageBatched);
    hx2 += batched.segment(k * nx, nx);
    EXPECT_LT((hx1 - hx2).lpNorm<Eigen::Infinity>(), 1e-12 * std::max(1.0, hx1.norm()))
        << "stage " << k;
    EXPECT_EQ(hu1, hu2);
  }
}

TEST(MapAvoidanceCost, LinearizationIsTheGradientsFirstOrderExpansion) {
  // Given three drones' map term over 7 stages (21 points: five groups of four and one more)
  // near the made pillar, unknown space free, and two points outside the field's volume, past
  // one face and past an edge (the lower-bound rule and its own Hessian)
  const OccupancyMap m = makeMap(pillarSpec(0.05), "pillar");
  DistanceFieldSettings free_outside;
  free_outside.unknown = UnknownSpace::kFree;
  const auto field = std::make_shared<const DistanceField>(m, free_outside);
  constexpr int kNx = 18, kStages = 7;
  const MapAvoidanceCost cost(std::vector<int>{0, 6, 12}, field, SigmoidParams{});
  const int size = cost.linearizationSize(kStages);
  if (size == 0) GTEST_SKIP() << "no four-lane field in this build: evaluated anew";
  EXPECT_EQ(size, 48 * 6);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    Vec xs = Vec::Random(kStages * kNx), v = Vec::Zero(kStages * kNx);
    for (int k = 0; k < kStages; ++k) {
      for (int off : {0, 6, 12}) {
        Vec3 p;
        do {
          p = uniformIn(Box3{Vec3(-1.9, -1.9, 0.2), Vec3(1.9, 1.9, 1.8)}, rng);
        } while (!awayFromCellFaces(*field, p) || (p.head<2>().norm() < 0.45));
        xs.segment<3>(k * kNx + off) = p;
        v.segment<3>(k * kNx + off) = Vec3(unit(rng), unit(rng), unit(rng));
      }
    }
    xs.segment<3>(3 * kNx + 6) = field->volume().max + Vec3(0.2, -2.0, -1.0);   // one axis out
    xs.segment<3>(5 * kNx + 12) = field->volume().max + Vec3(0.2, 0.15, -1.0);  // two axes out
    // When the term is linearised at xs
    Vec data(size), g0 = Vec::Zero(kStages * kNx), exact = Vec::Zero(kStages * kNx);
    cost.linearizeOverStages(0.0, 0.1, xs.data(), kNx, kStages, g0.data(), data.data());
    cost.addStateGradientOverStages(0.0, 0.1, xs.data(), kNx, kStages, exact.data());
    // Then the gradient it returns is the one evaluated anew
    EXPECT_LT((g0 - exact).lpNorm<Eigen::Infinity>(), 1e-12 * std::max(1.0, exact.norm()));
    // And at xs itself the expansion gives that gradient
    Vec at0 = Vec::Zero(kStages * kNx);
    cost.addLinearizedGradientOverStages(xs.data(), kNx, kStages, data.data(), at0.data());
    EXPECT_LT((at0 - exact).lpNorm<Eigen::Infinity>(), 1e-12 * std::max(1.0, exact.norm()));
    // And its change along v (H v) matches central differences of the gradient evaluated anew
    constexpr double kStep = 1e-6;
    const Vec xp = xs + kStep * v, xm = xs - kStep * v;
    Vec glin = Vec::Zero(kStages * kNx), gp = Vec::Zero(kStages * kNx),
        gm = Vec::Zero(kStages * kNx);
    cost.addLinearizedGradientOverStages(xp.data(), kNx, kStages, data.data(), glin.data());
    cost.addStateGradientOverStages(0.0, 0.1, xp.data(), kNx, kStages, gp.data());
    cost.addStateGradientOverStages(0.0, 0.1, xm.data(), kNx, kStages, gm.data());
    const Vec hv = (glin - exact) / kStep, numeric = (gp - gm) / (2 * kStep);
    for (int i = 0; i < hv.size(); ++i) {
      EXPECT_NEAR(hv[i], numeric[i], 1e-5 * std::max(1.0, numeric.cwiseAbs().maxCoeff()))
          << "trial " << trial << " entry " << i;
    }
    EXPECT_GT(numeric.norm(), 1e-2);  // the term acts on these points
  }
}

TEST(MapAvoidanceCost, ExpansionOutsideTheVolumeIsTheLowerBoundsHessian) {
  // Given one drone past a face, an edge and a corner of the made pillar's volume (unknown space
  // free), each time with the keep-out at its distance (where the sigmoid is steepest)
  const OccupancyMap m = makeMap(pillarSpec(0.05), "pillar");
  DistanceFieldSettings free_outside;
  free_outside.unknown = UnknownSpace::kFree;
  free_outside.max_distance = 5.0;
  const auto field = std::make_shared<const DistanceField>(m, free_outside);
  const Vec3 hi = field->volume().max;
  for (const Vec3& p : {Vec3(hi.x() + 0.2, 0.37, 1.13), Vec3(hi.x() + 0.2, hi.y() + 0.15, 1.13),
                        Vec3(hi.x() + 0.1, hi.y() + 0.15, hi.z() + 0.05)}) {
    SigmoidParams steep;
    steep.d = field->distance(p);
    const MapAvoidanceCost cost(0, field, steep);
    if (cost.linearizationSize(1) == 0) GTEST_SKIP() << "no four-lane field in this build";
    Vec x = Vec::Zero(6);
    x.head<3>() = p;
    // When the term is linearised there
    Vec data(cost.linearizationSize(1)), g0 = Vec::Zero(6);
    cost.linearizeOverStages(0.0, 0.1, x.data(), 6, 1, g0.data(), data.data());
    ASSERT_GT(g0.norm(), 1e-3) << "the term acts at " << p.transpose();
    // Then along each axis H e_a equals central differences of the gradient evaluated anew
    for (int a = 0; a < 3; ++a) {
      constexpr double kStep = 1e-6;
      Vec xp = x, xm = x, gl = Vec::Zero(6), gp = Vec::Zero(6), gm = Vec::Zero(6);
      xp[a] += kStep;
      xm[a] -= kStep;
      cost.addLinearizedGradientOverStages(xp.data(), 6, 1, data.data(), gl.data());
      cost.addStateGradientOverStages(0.0, 0.1, xp.data(), 6, 1, gp.data());
      cost.addStateGradientOverStages(0.0, 0.1, xm.data(), 6, 1, gm.data());
      const Vec hv = (gl - g0) / kStep, numeric = (gp - gm) / (2 * kStep);
      EXPECT_LT((hv - numeric).norm(), 1e-5 * std::max(1e-3, numeric.norm()))
          << "at " << p.transpose() << " along axis " << a << ": " << hv.transpose() << " vs "
          << numeric.transpose();
    }
  }
}

TEST(MapAvoidanceCost, LinearizedProductsApproximateTheSameDerivativeAsForwardDifferences) {
  // Given one drone tracking a target behind the made pillar with the map term, solved at t0
  const OccupancyMap m = makeMap(pillarSpec(0.05), "pillar");
  const auto field = std::make_shared<const DistanceField>(m);
  OptimalControlProblem p;
  addTrackingDronesWithMap(&p, field, {Vec3(1.5, 0.2, 1.0)});
  Vec6 x0 = Vec6::Zero();
  x0.head<3>() = Vec3(-1.0, 0.0, 1.0);
  const Vec w = Vec::Random(40);
  // When the condensed product is taken with and without the linearised map term, for two
  // forward-difference steps h
  std::vector<double> gaps;
  for (double h : {1e-3, 1e-4}) {
    Vec out[2];
    for (int lin = 0; lin < 2; ++lin) {
      SolverSettings s;
      s.fd_step = h;
      s.linearized_products = lin == 1;
      CmscgmresSolver solver(&p, s);
      if (s.linearized_products && p.stageBatchedLinearizationSize(9) == 0) {
        GTEST_SKIP() << "no four-lane field in this build: evaluated anew";
      }
      solver.initialize(0.0, x0);
      out[lin] = Vec::Zero(40);
      SolverTestAccess::condensedProduct(solver, 0.0, x0, Vec6::Zero(), w, out[lin]);
    }
    gaps.push_back((out[1] - out[0]).norm() / out[0].norm());
  }
  // Then both approximate the same directional derivative: they differ by O(h) (measured 1.3e-7
  // relative at the paper's h), about ten times less at h / 10 (a wrong Hessian leaves an O(1)
  // gap: 3e-5 at both with its xx entry set to 1)
  EXPECT_LT(gaps[0], 1e-5);
  EXPECT_LT(gaps[1], 0.2 * gaps[0]);
  EXPECT_GT(gaps[1], 0.0);
}

TEST(MapAvoidanceCost, SolverUpdatesWithItsExpansionDoNotAllocate) {
  if (!fleetmpc::test_support::kAllocationsCounted)
    GTEST_SKIP() << "allocations are not counted under ASan";
  // Given two drones tracking targets past the made pillar with the fleet's map term
  const OccupancyMap m = makeMap(pillarSpec(0.1), "pillar");
  const auto field = std::make_shared<const DistanceField>(m);
  OptimalControlProblem p;
  addTrackingDronesWithMap(&p, field, {Vec3(1.5, 0.5, 1.0), Vec3(1.5, -0.5, 1.0)});
  CmscgmresSolver solver(&p, SolverSettings{});
  Vec x0 = Vec::Zero(12);
  x0.segment<3>(0) = Vec3(-1.2, 0.4, 1.0);
  x0.segment<3>(6) = Vec3(-1.2, -0.4, 1.0);
  solver.initialize(0.0, x0);
  // When it updates (products through the expansion where this build has it)
  const long before = g_allocations.load();
  for (int k = 0; k < 20; ++k) {
    const SolveInfo info = solver.update(0.1 * k, x0);
    ASSERT_EQ(info.status, SolveStatus::kOk);
    x0 += 0.1 * Vec::Ones(12) * 0.05;
  }
  // Then nothing was allocated
  EXPECT_EQ(g_allocations.load() - before, 0);
}

TEST(MapAvoidanceCost, DoesNotAllocate) {
  if (!fleetmpc::test_support::kAllocationsCounted)
    GTEST_SKIP() << "allocations are not counted under ASan";
  const OccupancyMap m = makeMap(pillarSpec(0.1), "pillar");
  const auto field = std::make_shared<const DistanceField>(m);
  const MapAvoidanceCost cost(0, field, SigmoidParams{});
  const MapAvoidanceCost fleet(std::vector<int>{0, 6, 12, 18, 24}, field, SigmoidParams{});
  Vec x = Vec::Zero(30), u = Vec::Zero(20), gx = Vec::Zero(30), gu = Vec::Zero(20);
  for (int i = 0; i < 5; ++i) x.segment<3>(6 * i) = Vec3(0.7, 0.2 - 0.3 * i, 1.0);
  const long before = g_allocations.load();
  double sum = 0;
  for (int i = 0; i < 100; ++i) {
    x[0] += 0.01;
    sum += cost.value(0, x, u) + fleet.value(0, x, u);
    cost.addGradient(0, x, u, gx, gu);
    fleet.addGradient(0, x, u, gx, gu);
  }
  EXPECT_EQ(g_allocations.load() - before, 0);
  EXPECT_GT(sum, 0.0);
}

// ---------------------------------------------------------------------------------------------
// Synthetic maps

TEST(MapSpec, MadeMapWritesAndLoadsBack) {
  // Given the committed paper pillar spec
  const std::string dir = scratchDir();
  const std::string spec_path = kSpecs + "/paper_pillar.yaml";
  const MapSpec spec = loadMapSpec(spec_path);
  EXPECT_DOUBLE_EQ(spec.resolution, 0.05);
  ASSERT_EQ(spec.shapes.size(), 1u);
  // When it is made and written as .bt
  const OccupancyMap made = makeMap(spec, spec_path);
  writeBinaryMap(made, dir + "/pillar.bt");
  const OccupancyMap back = OccupancyMap::load(dir + "/pillar.bt");
  // Then it reads back with the same occupied volume, the pillar's voxels: about pi r^2 z / h^3
  EXPECT_EQ(back.occupiedVoxelCount(), made.occupiedVoxelCount());
  const double expected = M_PI * 0.1 * 0.1 * 3.0 / std::pow(0.05, 3);
  EXPECT_NEAR(static_cast<double>(back.occupiedVoxelCount()), expected, 0.35 * expected);
  // A known point inside the pillar is occupied, one beside it free, one outside the bounds unknown
  EXPECT_EQ(back.occupancyAt(Vec3(0.01, 0.01, 1.5)), Occupancy::kOccupied);
  EXPECT_EQ(back.occupancyAt(Vec3(1.0, -1.0, 1.0)), Occupancy::kFree);
  EXPECT_EQ(back.occupancyAt(Vec3(0.0, 0.0, 3.5)), Occupancy::kUnknown);
  EXPECT_NEAR(back.bounds().min.x(), -3.0, 1e-9);
  EXPECT_NEAR(back.bounds().max.z(), 3.0, 1e-9);
  // And pruning made it small: far fewer leaves than voxels
  EXPECT_LT(back.leafCount(), 120u * 120 * 60 / 20);
}

TEST(MapSpec, FactoryShelvesSpecBuildsRowsOfShelves) {
  const std::string spec_path = kSpecs + "/factory_shelves.yaml";
  const MapSpec spec = loadMapSpec(spec_path);
  const OccupancyMap m = makeMap(spec, spec_path);
  // Shelves: 15 boxes of 2.5 x 0.8 x 2.2 m; the wall 0.2 x 3 x 3 m (voxel centres inside).
  EXPECT_EQ(m.occupancyAt(Vec3(3.0, 2.0, 1.0)), Occupancy::kOccupied);   // first shelf, row 1
  EXPECT_EQ(m.occupancyAt(Vec3(4.75, 2.0, 1.0)), Occupancy::kFree);      // cross gap
  EXPECT_EQ(m.occupancyAt(Vec3(3.0, 3.5, 1.0)), Occupancy::kFree);       // aisle
  EXPECT_EQ(m.occupancyAt(Vec3(3.0, 2.0, 2.5)), Occupancy::kFree);       // above the shelf
  EXPECT_EQ(m.occupancyAt(Vec3(18.5, 1.0, 2.0)), Occupancy::kOccupied);  // partition wall
  const double shelves = 15 * 2.5 * 0.8 * 2.2, wall = 0.2 * 3 * 3;
  EXPECT_NEAR(m.occupiedVoxelCount() * std::pow(0.1, 3), shelves + wall, 0.15 * (shelves + wall));
}

/// Writes `yaml` as a spec and expects loadMapSpec to fail naming file:key and the fault.
void expectSpecError(const std::string& yaml, const std::string& key_and_fault) {
  const std::string path = scratchDir() + "/spec.yaml";
  writeBytes(path, yaml);
  try {
    loadMapSpec(path);
    ADD_FAILURE() << "no MapError for " << yaml;
  } catch (const MapError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(path + ":" + key_and_fault), std::string::npos)
        << "expected '" << path << ":" << key_and_fault << "' in: " << msg;
  }
}

const char* kGoodHead = "resolution: 0.1\nbounds: {min: [0, 0, 0], max: [2, 2, 2]}\n";

TEST(MapSpec, ValidSpecWithEveryShapeTypeLoads) {
  const std::string path = scratchDir() + "/spec.yaml";
  writeBytes(path, std::string(kGoodHead) +
                       "shapes:\n"
                       "  - {type: box, min: [0.2, 0.2, 0], max: [0.5, 0.5, 1]}\n"
                       "  - {type: pillar, center: [1, 1], radius: 0.2}\n"
                       "  - {type: wall, from: [0, 1.8], to: [2, 1.8], thickness: 0.2, z: [0, 1]}\n"
                       "  - {type: shelf_row, origin: [0.1, 0.1], axis: y, count: 2, length: 0.5,"
                       " depth: 0.3, height: 0.5, gap: 0.2}\n");
  const MapSpec spec = loadMapSpec(path);
  ASSERT_EQ(spec.shapes.size(), 4u);
  const OccupancyMap m = makeMap(spec, path);
  EXPECT_EQ(m.occupancyAt(Vec3(1.0, 1.0, 1.9)), Occupancy::kOccupied);    // pillar: full height
  EXPECT_EQ(m.occupancyAt(Vec3(1.0, 1.8, 1.5)), Occupancy::kFree);        // above the wall
  EXPECT_EQ(m.occupancyAt(Vec3(0.2, 0.85, 0.25)), Occupancy::kOccupied);  // second shelf
}

TEST(MapSpec, BadSpecsNameFileKeyAndFault) {
  expectSpecError("bounds: {min: [0, 0, 0], max: [2, 2, 2]}\nshapes: []\n", "resolution: missing");
  expectSpecError("resolution: -1\nbounds: {min: [0, 0, 0], max: [2, 2, 2]}\nshapes: []\n",
                  "resolution: must be > 0");
  expectSpecError("resolution: 0.1\nbounds: {min: [0, 0], max: [2, 2, 2]}\nshapes: []\n",
                  "bounds.min: must be a list of 3 numbers");
  expectSpecError("resolution: 0.1\nbounds: {min: [0, 0, 3], max: [2, 2, 2]}\nshapes: []\n",
                  "bounds: needs min < max");
  expectSpecError(std::string(kGoodHead) + "colour: red\nshapes: []\n", "colour: unknown key");
  expectSpecError(std::string(kGoodHead) + "shapes:\n  - {type: cone, radius: 1}\n",
                  "shapes[0].type: unknown shape type 'cone'");
  expectSpecError(
      std::string(kGoodHead) + "shapes:\n  - {type: pillar, center: [1, 1], radius: -0.2}\n",
      "shapes[0].radius: must be > 0");
  expectSpecError(
      std::string(kGoodHead) + "shapes:\n  - {type: pillar, centre: [1, 1], radius: 1}\n",
      "shapes[0].centre: unknown key");
  expectSpecError(std::string(kGoodHead) + "shapes:\n  - {type: box, min: [0, 0, 0]}\n",
                  "shapes[0].max: missing");
  expectSpecError(std::string(kGoodHead) +
                      "shapes:\n  - {type: shelf_row, origin: [0, 0], axis: z, count: 2, length: 1,"
                      " depth: 1, height: 1, gap: 0}\n",
                  "shapes[0].axis: must be x or y");
  expectSpecError(std::string(kGoodHead) + "shapes: [\n", "");  // syntax error: file:line:col
  expectSpecError("resolution: 1e-6\nbounds: {min: [0, 0, 0], max: [2, 2, 2]}\nshapes: []\n",
                  "resolution: must be in [0.001, 10] m, got 1e-6");
  expectSpecError("resolution: 1e6\nbounds: {min: [0, 0, 0], max: [2, 2, 2]}\nshapes: []\n",
                  "resolution: must be in [0.001, 10] m, got 1e6");
  // A body (one entry of shapes) given twice, and a key given twice.
  expectSpecError(std::string(kGoodHead) +
                      "shapes:\n  - {type: pillar, center: [1, 1], radius: 0.2}\n"
                      "  - {type: box, min: [0, 0, 0], max: [1, 1, 1]}\n"
                      "  - {type: pillar, center: [1, 1], radius: 0.2}\n",
                  "shapes[2]: the same body as shapes[0]");
  expectSpecError(std::string(kGoodHead) + "resolution: 0.2\nshapes: []\n",
                  "resolution: given twice (lines 1 and 3)");
  expectSpecError(std::string(kGoodHead) +
                      "shapes:\n  - {type: pillar, center: [1, 1], radius: 0.2, radius: 0.5}\n",
                  "shapes[0].radius: given twice");
}

TEST(MapSpec, EveryShippedSpecAndTestMapLoads) {
  int specs = 0;
  for (const auto& entry : fs::directory_iterator(kSpecs)) {
    if (entry.path().extension() != ".yaml") continue;
    SCOPED_TRACE(entry.path().string());
    EXPECT_NO_THROW(loadMapSpec(entry.path().string()));
    ++specs;
  }
  EXPECT_GE(specs, 2);
  for (const auto& entry : fs::directory_iterator(kMaps)) {
    if (entry.path().extension() != ".bt") continue;
    SCOPED_TRACE(entry.path().string());
    EXPECT_NO_THROW(OccupancyMap::load(entry.path().string()));
  }
}

TEST(MapSpec, SpecWithoutObstaclesIsRefused) {
  MapSpec spec;
  spec.resolution = 0.1;
  spec.bounds = {Vec3(0, 0, 0), Vec3(1, 1, 1)};
  EXPECT_THROW(makeMap(spec, "empty spec"), MapError);
}

TEST(MapSpec, SpecTooFineForMemoryIsRefusedAtOnce) {
  // 1 cm voxels over a 30 m hall: 2.7e10 voxels. Refused before building, naming the fix.
  MapSpec spec = pillarSpec(0.01);
  spec.bounds = {Vec3(-15, -15, 0), Vec3(15, 15, 30)};
  try {
    makeMap(spec, "fine.yaml");
    FAIL() << "expected a MapError";
  } catch (const MapError& e) {
    EXPECT_NE(std::string(e.what()).find("fine.yaml:resolution:"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("coarsen"), std::string::npos) << e.what();
  }
}

TEST(DistanceField, HugeMaxDistanceNeitherOverflowsNorGrowsTheGrid) {
  // The padding is clamped to the key range in doubles before any integer arithmetic (UBSan in CI
  // checks the overflow this used to be), and beyond the map one layer of unknown cells stands
  // for all of it: the grid stays the map's size and the distances stay true.
  const OccupancyMap made = makeMap(pillarSpec(0.1), "pillar");
  DistanceFieldSettings s, huge;
  s.unknown = huge.unknown = UnknownSpace::kFree;
  huge.max_distance = 1e12;
  const DistanceField f(made, s), g(made, huge);
  EXPECT_LE(g.buildCellCount(), 4 * f.buildCellCount());
  const Vec3 p(1.2, 0.3, 1.5);
  EXPECT_NEAR(g.distance(p), f.distance(p), 1e-6);
  EXPECT_TRUE(std::isfinite(g.distance(Vec3(2.9, 2.9, 0.1))));
}

// ---------------------------------------------------------------------------------------------
// Command line

int runCli(const std::string& args) {
  const std::string cmd = std::string(FLEETMPC_CLI) + " " + args + " > /dev/null 2>&1";
  const int rc = std::system(cmd.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

TEST(MapCommands, MakeThenInfoSucceedAndBadInputExitsWith2) {
  const std::string dir = scratchDir();
  EXPECT_EQ(runCli("map make " + kSpecs + "/paper_pillar.yaml " + dir + "/pillar.bt"), 0);
  EXPECT_TRUE(fs::exists(dir + "/pillar.bt"));
  EXPECT_EQ(runCli("map info " + dir + "/pillar.bt --queries 1000"), 0);
  EXPECT_EQ(runCli("map info " + dir +
                   "/pillar.bt --volume -1,-1,0,1,1,2 --unknown free "
                   "--queries 0"),
            0);
  EXPECT_EQ(runCli("map info " + dir + "/missing.bt"), 2);
  EXPECT_EQ(runCli("map info " + dir + "/pillar.bt --volume 10,10,10,11,11,11"), 2);
  EXPECT_EQ(runCli("map info " + dir + "/pillar.bt --volume 1,2,3"), 2);
  writeBytes(dir + "/bad.yaml", "resolution: 0\n");
  EXPECT_EQ(runCli("map make " + dir + "/bad.yaml " + dir + "/bad.bt"), 2);
}

}  // namespace
}  // namespace fleetmpc
