#pragma once
/// OctoMap occupancy maps (.bt, .ot) loaded with OctoMap's own readers after validating the file.
#include <array>
#include <cstddef>
#include <memory>
#include <stdexcept>
#include <string>

#include "fleetmpc/core/types.hpp"

namespace octomap {
class OcTree;
}

namespace fleetmpc {

/// A map that cannot be used: the message names the file and the fault.
class MapError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Axis-aligned box [min, max] in metres (world frame of the map).
struct Box3 {
  Vec3 min = Vec3::Zero();
  Vec3 max = Vec3::Zero();
  bool contains(const Vec3& p) const {
    return (p.array() >= min.array()).all() && (p.array() <= max.array()).all();
  }
};

/// Inclusive range of OcTree keys (finest-level voxel indices) per axis.
struct KeyBox {
  std::array<int, 3> min{0, 0, 0};
  std::array<int, 3> max{-1, -1, -1};
};

enum class Occupancy { kFree, kOccupied, kUnknown };

/// An OctoMap OcTree with the statistics the planner needs. Immutable after construction.
class OccupancyMap {
 public:
  /// Loads FILE.bt (OcTree::readBinary) or FILE.ot (AbstractOcTree::read, must hold an OcTree).
  /// The header and the node stream are checked before OctoMap sees them, so a damaged file gives
  /// a MapError (missing, unreadable, empty, truncated, wrong format, bad header, no occupied
  /// voxel) instead of an abort, an absurd allocation or unbounded recursion inside OctoMap.
  static OccupancyMap load(const std::string& path);

  /// Takes a tree built in memory (synthetic maps, tests). `source` names it in messages.
  /// Throws MapError if the tree has no occupied voxel.
  OccupancyMap(std::unique_ptr<octomap::OcTree> tree, std::string source);
  ~OccupancyMap();
  OccupancyMap(OccupancyMap&&) noexcept;
  OccupancyMap& operator=(OccupancyMap&&) noexcept;

  const std::string& source() const { return source_; }
  double resolution() const { return resolution_; }
  /// Bounds of the known (free or occupied) leaves, on voxel faces.
  const Box3& bounds() const { return bounds_; }
  const KeyBox& keyBounds() const { return key_bounds_; }
  std::size_t leafCount() const { return leaf_count_; }
  std::size_t occupiedLeafCount() const { return occupied_leaf_count_; }
  /// Occupied volume in finest-resolution voxels (a pruned leaf of depth k counts 8^(16-k)).
  std::size_t occupiedVoxelCount() const { return occupied_voxel_count_; }
  /// Heap memory of the octree as OctoMap reports it.
  std::size_t memoryBytes() const;
  /// Occupancy of the finest voxel containing p (kUnknown outside the map or in unseen space).
  Occupancy occupancyAt(const Vec3& p) const;
  const octomap::OcTree& tree() const { return *tree_; }

 private:
  void computeStatistics();
  std::unique_ptr<octomap::OcTree> tree_;
  std::string source_;
  double resolution_ = 0.0;
  Box3 bounds_;
  KeyBox key_bounds_;
  std::size_t leaf_count_ = 0, occupied_leaf_count_ = 0, occupied_voxel_count_ = 0;
};

}  // namespace fleetmpc
