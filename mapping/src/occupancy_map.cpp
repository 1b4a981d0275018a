#include "fleetmpc/mapping/occupancy_map.hpp"

#include <octomap/AbstractOcTree.h>
#include <octomap/OcTree.h>

#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <utility>

namespace fleetmpc {
namespace {

// First lines OctoMap writes (AbstractOccupancyOcTree::binaryFileHeader,
// AbstractOcTree::fileHeader); OctoMap accepts any first line that starts with them.
constexpr const char* kBinaryHeader = "# Octomap OcTree binary file";
constexpr const char* kFullHeader = "# Octomap OcTree file";
constexpr int kTreeDepth = 16;  // OcTree's fixed depth

enum class FileFormat { kBinary, kFull };

const char* extensionOf(FileFormat f) {
  return f == FileFormat::kBinary ? ".bt" : ".ot";
}

[[noreturn]] void fail(const std::string& path, const std::string& fault) {
  throw MapError("map file '" + path + "': " + fault);
}

std::string readWholeFile(const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (!fs::exists(st)) fail(path, "file not found");
  if (fs::is_directory(st)) fail(path, "is a directory, not a map file");
  if (!fs::is_regular_file(st)) fail(path, "is not a regular file");
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path, std::string("cannot be opened for reading (") + std::strerror(errno) + ")");
  std::ostringstream buffer;
  buffer << in.rdbuf();
  if (in.bad()) fail(path, "read error");
  std::string bytes = buffer.str();
  if (bytes.empty()) fail(path, "file is empty (0 bytes)");
  return bytes;
}

/// What the text header of an OctoMap file says, parsed the way AbstractOcTree::readHeader does.
struct Header {
  std::string id;
  unsigned long long size = 0;
  double resolution = 0.0;
  std::size_t data_offset = 0;  ///< first byte of the node stream
};

class HeaderParser {
 public:
  HeaderParser(const std::string& path, const std::string& bytes) : path_(path), b_(bytes) {}

  Header parse(FileFormat expected) {
    const std::size_t eol = b_.find('\n');
    const std::string first =
        b_.substr(0, eol == std::string::npos ? std::min<std::size_t>(b_.size(), 80) : eol);
    const auto startsWith = [&](const char* h) { return first.compare(0, std::strlen(h), h) == 0; };
    const bool binary = startsWith(kBinaryHeader), full = startsWith(kFullHeader);
    if (!binary && !full) {
      fail(path_, std::string("not an OctoMap file: the first line is not '") +
                      (expected == FileFormat::kBinary ? kBinaryHeader : kFullHeader) + "'");
    }
    const FileFormat actual = binary ? FileFormat::kBinary : FileFormat::kFull;
    if (actual != expected) {
      fail(path_, std::string("wrong format: the content is an OctoMap ") +
                      (binary ? "binary (.bt)" : "full (.ot)") + " file but the name ends in " +
                      extensionOf(expected) + "; rename it to " + extensionOf(actual));
    }
    if (eol == std::string::npos) fail(path_, "truncated: the file ends inside the header");
    pos_ = eol + 1;
    Header h;
    bool have_size = false, have_data = false;
    while (!have_data) {
      const std::string token = nextToken();
      if (token.empty()) fail(path_, "truncated: the header ends before its 'data' line");
      if (token == "data") {
        skipLine();
        have_data = true;
      } else if (token[0] == '#') {
        skipLine();
      } else if (token == "id") {
        h.id = nextToken();
      } else if (token == "res") {
        const std::string v = nextToken();
        char* end = nullptr;
        h.resolution = std::strtod(v.c_str(), &end);
        if (v.empty() || *end != '\0' || !std::isfinite(h.resolution) || h.resolution <= 0.0) {
          fail(path_, "bad header: resolution '" + v + "' is not a positive number");
        }
        // 1 mm to 10 m: finer is no sensor's map (and 2^15 voxels then span 33 m), coarser blurs
        // every obstacle indoors away.
        if (h.resolution < 1e-3 || h.resolution > 10.0) {
          fail(path_, "bad header: resolution must be in [0.001, 10] m, got " + v.substr(0, 40));
        }
      } else if (token == "size") {
        const std::string v = nextToken();
        char* end = nullptr;
        errno = 0;
        h.size = std::strtoull(v.c_str(), &end, 10);
        if (v.empty() || v[0] == '-' || *end != '\0' || errno == ERANGE) {
          fail(path_, "bad header: size '" + v + "' is not a node count");
        }
        have_size = true;
      } else {
        fail(path_, "bad header: unknown keyword '" + token.substr(0, 40) + "'");
      }
    }
    if (h.id.empty()) fail(path_, "bad header: no 'id' line");
    if (h.id == "1") h.id = "OcTree";  // OctoMap's deprecated id, which it renames the same way
    if (h.resolution <= 0.0) fail(path_, "bad header: no 'res' line");
    if (!have_size) fail(path_, "bad header: no 'size' line");
    if (h.id != "OcTree") {
      fail(path_, "unsupported octree type '" + h.id.substr(0, 40) +
                      "' (only OcTree; convert other types, e.g. ColorOcTree, to an OcTree)");
    }
    if (h.size == 0) fail(path_, "map is empty: the header declares 0 nodes");
    h.data_offset = pos_;
    return h;
  }

 private:
  // As `istream >> std::string`: skip whitespace, read up to the next whitespace.
  std::string nextToken() {
    while (pos_ < b_.size() && std::isspace(static_cast<unsigned char>(b_[pos_]))) ++pos_;
    const std::size_t start = pos_;
    while (pos_ < b_.size() && !std::isspace(static_cast<unsigned char>(b_[pos_]))) ++pos_;
    return b_.substr(start, pos_ - start);
  }
  void skipLine() {
    while (pos_ < b_.size() && b_[pos_] != '\n') ++pos_;
    if (pos_ < b_.size()) ++pos_;
  }
  const std::string& path_;
  const std::string& b_;
  std::size_t pos_ = 0;
};

/// Walks the node stream exactly as OctoMap's recursive readers will, without building anything:
/// checks that it ends inside the file, does not nest deeper than the tree depth (OctoMap would
/// recurse without bound on garbage), holds the declared number of nodes and, for .ot, finite
/// occupancy values.
class NodeStreamChecker {
 public:
  NodeStreamChecker(const std::string& path, const std::string& bytes, const Header& h)
      : path_(path), b_(bytes), h_(h), pos_(h.data_offset) {}

  void check(FileFormat format) {
    nodes_ = 1;  // the root
    if (format == FileFormat::kBinary) {
      binaryNode(0);
    } else {
      fullNode(0);
    }
    if (nodes_ != h_.size) {
      fail(path_, "corrupt data: the header declares " + std::to_string(h_.size) +
                      " nodes but the data holds " + std::to_string(nodes_));
    }
  }

 private:
  void need(std::size_t n) {
    if (pos_ + n > b_.size()) {
      fail(path_, "truncated: the node data ends at byte " + std::to_string(b_.size()) + " after " +
                      std::to_string(nodes_) + " of " + std::to_string(h_.size) +
                      " declared nodes");
    }
  }
  void tooDeep() {
    fail(path_, "corrupt data: nodes nest deeper than the tree depth of " +
                    std::to_string(kTreeDepth) + " (byte " + std::to_string(pos_) + ")");
  }
  void tooMany() {
    fail(path_, "corrupt data: more nodes than the " + std::to_string(h_.size) +
                    " the header declares (byte " + std::to_string(pos_) + ")");
  }

  // OccupancyOcTreeBase::readBinaryNode: two bytes, 2 bits per child (01 occupied leaf, 10 free
  // leaf, 11 inner node read recursively after the eight codes, 00 no child).
  void binaryNode(int depth) {
    need(2);
    const auto c1 = static_cast<unsigned char>(b_[pos_]);
    const auto c2 = static_cast<unsigned char>(b_[pos_ + 1]);
    pos_ += 2;
    bool inner[8];
    for (int i = 0; i < 8; ++i) {
      const unsigned code = ((i < 4 ? c1 : c2) >> (2 * (i % 4))) & 3u;
      inner[i] = code == 3u;
      if (code != 0u) {
        if (depth + 1 > kTreeDepth) tooDeep();
        if (++nodes_ > h_.size) tooMany();
      }
    }
    for (int i = 0; i < 8; ++i) {
      if (!inner[i]) continue;
      if (depth + 1 >= kTreeDepth) tooDeep();  // a finest-level node cannot have children
      binaryNode(depth + 1);
    }
  }

  // OcTreeBaseImpl::readNodesRecurs for OcTreeNode: float log-odds, one byte of child bits, then
  // each existing child in order.
  void fullNode(int depth) {
    need(sizeof(float) + 1);
    float log_odds;
    std::memcpy(&log_odds, b_.data() + pos_, sizeof(float));
    if (!std::isfinite(log_odds)) {
      fail(path_, "corrupt data: non-finite occupancy value at byte " + std::to_string(pos_));
    }
    const auto children = static_cast<unsigned char>(b_[pos_ + sizeof(float)]);
    pos_ += sizeof(float) + 1;
    for (int i = 0; i < 8; ++i) {
      if (!(children & (1u << i))) continue;
      if (depth + 1 > kTreeDepth) tooDeep();
      if (++nodes_ > h_.size) tooMany();
      fullNode(depth + 1);
    }
  }

  const std::string& path_;
  const std::string& b_;
  const Header& h_;
  std::size_t pos_;
  unsigned long long nodes_ = 0;
};

}  // namespace

OccupancyMap OccupancyMap::load(const std::string& path) {
  const std::string ext = std::filesystem::path(path).extension().string();
  FileFormat format;
  if (ext == ".bt") {
    format = FileFormat::kBinary;
  } else if (ext == ".ot") {
    format = FileFormat::kFull;
  } else {
    fail(path, "unsupported extension '" + ext + "' (expected .bt or .ot)");
  }
  const std::string bytes = readWholeFile(path);
  const Header header = HeaderParser(path, bytes).parse(format);
  NodeStreamChecker(path, bytes, header).check(format);

  // The file is well formed: OctoMap's own readers build the tree.
  std::istringstream stream(bytes, std::ios::binary);
  std::unique_ptr<octomap::OcTree> tree;
  if (format == FileFormat::kBinary) {
    tree = std::make_unique<octomap::OcTree>(header.resolution);
    if (!tree->readBinary(stream)) fail(path, "OctoMap's readBinary rejected the file");
  } else {
    std::unique_ptr<octomap::AbstractOcTree> any(octomap::AbstractOcTree::read(stream));
    if (!any) fail(path, "OctoMap's AbstractOcTree::read rejected the file");
    auto* as_octree = dynamic_cast<octomap::OcTree*>(any.get());
    if (!as_octree) fail(path, "holds a '" + any->getTreeType() + "', not an OcTree");
    any.release();
    tree.reset(as_octree);
  }
  if (tree->size() != header.size) {
    fail(path, "OctoMap read " + std::to_string(tree->size()) + " nodes, the header declares " +
                   std::to_string(header.size));
  }
  return OccupancyMap(std::move(tree), path);
}

OccupancyMap::OccupancyMap(std::unique_ptr<octomap::OcTree> tree, std::string source)
    : tree_(std::move(tree)), source_(std::move(source)) {
  if (!tree_) throw MapError("map '" + source_ + "': no tree");
  resolution_ = tree_->getResolution();
  computeStatistics();
  if (occupied_leaf_count_ == 0) {
    throw MapError("map file '" + source_ + "': map has no occupied voxels (" +
                   std::to_string(leaf_count_) + " leaves, all free)");
  }
}

OccupancyMap::~OccupancyMap() = default;
OccupancyMap::OccupancyMap(OccupancyMap&&) noexcept = default;
OccupancyMap& OccupancyMap::operator=(OccupancyMap&&) noexcept = default;

void OccupancyMap::computeStatistics() {
  constexpr int kBig = std::numeric_limits<int>::max();
  key_bounds_.min = {kBig, kBig, kBig};
  key_bounds_.max = {-1, -1, -1};
  leaf_count_ = occupied_leaf_count_ = occupied_voxel_count_ = 0;
  for (auto it = tree_->begin_leafs(), end = tree_->end_leafs(); it != end; ++it) {
    ++leaf_count_;
    // A leaf at depth k spans 2^(16-k) finest voxels per axis from its index key upward.
    const int span = 1 << (tree_->getTreeDepth() - it.getDepth());
    const octomap::OcTreeKey lo = it.getIndexKey();
    for (int a = 0; a < 3; ++a) {
      key_bounds_.min[a] = std::min(key_bounds_.min[a], static_cast<int>(lo[a]));
      key_bounds_.max[a] = std::max(key_bounds_.max[a], static_cast<int>(lo[a]) + span - 1);
    }
    if (tree_->isNodeOccupied(*it)) {
      ++occupied_leaf_count_;
      occupied_voxel_count_ += static_cast<std::size_t>(span) * span * span;
    }
  }
  if (leaf_count_ == 0) throw MapError("map file '" + source_ + "': map has no nodes");
  // Voxel faces of the key range: key k covers [(k - 2^15) h, (k - 2^15 + 1) h).
  const int offset = 1 << (tree_->getTreeDepth() - 1);
  for (int a = 0; a < 3; ++a) {
    bounds_.min[a] = (key_bounds_.min[a] - offset) * resolution_;
    bounds_.max[a] = (key_bounds_.max[a] + 1 - offset) * resolution_;
  }
}

std::size_t OccupancyMap::memoryBytes() const {
  return tree_->memoryUsage();
}

Occupancy OccupancyMap::occupancyAt(const Vec3& p) const {
  octomap::OcTreeKey key;
  if (!tree_->coordToKeyChecked(p.x(), p.y(), p.z(), key)) return Occupancy::kUnknown;
  const octomap::OcTreeNode* node = tree_->search(key);
  if (!node) return Occupancy::kUnknown;
  return tree_->isNodeOccupied(node) ? Occupancy::kOccupied : Occupancy::kFree;
}

}  // namespace fleetmpc
