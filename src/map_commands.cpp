// fleetmpc map info / map make: inspect an OctoMap file and its distance field, build synthetic
// maps from a YAML spec. Mapping faults (MapError) leave as InputError: exit code 2.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "commands.hpp"
#include "fleetmpc/mapping/distance_field.hpp"
#include "fleetmpc/mapping/map_spec.hpp"
#include "fleetmpc/mapping/occupancy_map.hpp"

namespace {

using namespace fleetmpc;

Box3 parseVolume(const std::string& text) {
  std::vector<double> v;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    try {
      std::size_t used = 0;
      v.push_back(std::stod(item, &used));
      if (used != item.size()) throw std::invalid_argument(item);
    } catch (const std::exception&) {
      throw InputError("--volume: '" + item + "' is not a number");
    }
  }
  if (v.size() != 6) {
    throw InputError("--volume: expected xmin,ymin,zmin,xmax,ymax,zmax (got " +
                     std::to_string(v.size()) + " numbers)");
  }
  Box3 b;
  b.min = Vec3(v[0], v[1], v[2]);
  b.max = Vec3(v[3], v[4], v[5]);
  if (!(b.min.array() < b.max.array()).all()) throw InputError("--volume: needs min < max");
  return b;
}

double megabytes(std::size_t bytes) {
  return bytes / 1e6;
}

/// Mean time of one distanceAndGradient at random points of the volume [ns].
double timeQueries(const DistanceField& field, int count) {
  std::mt19937 rng(1);
  const Box3& v = field.volume();
  std::vector<Vec3> points(1024);
  for (Vec3& p : points) {
    for (int a = 0; a < 3; ++a) {
      p[a] = std::uniform_real_distribution<double>(v.min[a], v.max[a])(rng);
    }
  }
  double sink = 0.0;
  Vec3 g;
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < count; ++i) {
    sink += field.distanceAndGradient(points[i & 1023], &g) + g.x();
  }
  const double ns =
      std::chrono::duration<double, std::nano>(std::chrono::steady_clock::now() - t0).count();
  if (sink == 42.4242) std::printf(" ");  // keeps the loop from being optimised away
  return ns / count;
}

}  // namespace

namespace fleetmpc {

void addMapCommands(CLI::App& app, int& exit_code) {
  CLI::App* map = app.add_subcommand("map", "OctoMap maps: inspect, build synthetic ones");
  map->require_subcommand(1);

  struct InfoArgs {
    std::string file, volume, unknown = "occupied", method = "exact";
    double max_distance = DistanceFieldSettings{}.max_distance;
    int queries = 1000000;
  };
  auto info_args = std::make_shared<InfoArgs>();
  CLI::App* info = map->add_subcommand(
      "info", "resolution, bounds, counts and memory of a map, and its distance field's build");
  info->add_option("file", info_args->file, "map file (.bt or .ot)")->required();
  info->add_option("--volume", info_args->volume,
                   "flight volume xmin,ymin,zmin,xmax,ymax,zmax [m] (default: the map's bounds)");
  info->add_option("--unknown", info_args->unknown, "unknown space: occupied (default) or free")
      ->check(CLI::IsMember({"occupied", "free"}));
  info->add_option("--method", info_args->method, "distance transform: exact or dynamicedt3d")
      ->check(CLI::IsMember({"exact", "dynamicedt3d"}));
  info->add_option("--max-distance", info_args->max_distance,
                   "distance at which the field saturates [m]")
      ->check(CLI::PositiveNumber);
  info->add_option("--queries", info_args->queries, "distanceAndGradient calls to time (0: none)")
      ->check(CLI::Range(0, 100000000));
  info->callback([info_args, &exit_code] {
    const InfoArgs& a = *info_args;
    DistanceFieldSettings s;
    if (!a.volume.empty()) s.arena = parseVolume(a.volume);
    s.unknown = a.unknown == "free" ? UnknownSpace::kFree : UnknownSpace::kOccupied;
    s.method = a.method == "dynamicedt3d" ? EdtMethod::kDynamicEdt3d : EdtMethod::kExact;
    s.max_distance = a.max_distance;
    try {
      const auto t0 = std::chrono::steady_clock::now();
      const OccupancyMap m = OccupancyMap::load(a.file);
      const double load_s =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      const Box3& b = m.bounds();
      std::printf("map %s\n", a.file.c_str());
      std::printf("  resolution      %.4g m\n", m.resolution());
      std::printf("  bounds          [%.3f, %.3f, %.3f] .. [%.3f, %.3f, %.3f] m\n", b.min.x(),
                  b.min.y(), b.min.z(), b.max.x(), b.max.y(), b.max.z());
      std::printf("  leaves          %zu (%zu occupied, %zu occupied finest voxels)\n",
                  m.leafCount(), m.occupiedLeafCount(), m.occupiedVoxelCount());
      std::printf("  octree memory   %.2f MB, loaded in %.3f s\n", megabytes(m.memoryBytes()),
                  load_s);
      const DistanceField f(m, s);
      const Box3& v = f.volume();
      std::printf("distance field (%s, unknown %s, max distance %.2f m)\n", toString(f.method()),
                  toString(f.unknownSpace()), f.maxDistance());
      std::printf("  volume          [%.3f, %.3f, %.3f] .. [%.3f, %.3f, %.3f] m (node box)\n",
                  v.min.x(), v.min.y(), v.min.z(), v.max.x(), v.max.y(), v.max.z());
      std::printf("  nodes           %d x %d x %d = %zu, %.2f MB\n", f.dims()[0], f.dims()[1],
                  f.dims()[2], f.nodeCount(), megabytes(f.memoryBytes()));
      std::printf("  build           %.3f s over %zu cells, scratch %.2f MB\n", f.buildSeconds(),
                  f.buildCellCount(), megabytes(f.buildScratchBytes()));
      if (a.queries > 0) {
        std::printf("  query           %.1f ns per distanceAndGradient (mean of %d)\n",
                    timeQueries(f, a.queries), a.queries);
      }
    } catch (const MapError& e) {
      throw InputError(e.what());
    }
    exit_code = 0;
  });

  struct MakeArgs {
    std::string spec, out;
  };
  auto make_args = std::make_shared<MakeArgs>();
  CLI::App* make = map->add_subcommand("make", "build a synthetic .bt map from a YAML spec");
  make->add_option("spec", make_args->spec, "map spec YAML (see mapping/.../map_spec.hpp)")
      ->required();
  make->add_option("out", make_args->out, "output .bt file")->required();
  make->callback([make_args, &exit_code] {
    const MakeArgs& a = *make_args;
    if (std::filesystem::path(a.out).extension() != ".bt") {
      throw InputError("map make: the output '" + a.out + "' must end in .bt");
    }
    try {
      const MapSpec spec = loadMapSpec(a.spec);
      const OccupancyMap m = makeMap(spec, a.spec);
      writeBinaryMap(m, a.out);
      const OccupancyMap back = OccupancyMap::load(a.out);  // what others will read
      std::printf("wrote %s: resolution %.4g m, %zu leaves, %zu occupied voxels, %zu bytes\n",
                  a.out.c_str(), back.resolution(), back.leafCount(), back.occupiedVoxelCount(),
                  static_cast<std::size_t>(std::filesystem::file_size(a.out)));
    } catch (const MapError& e) {
      throw InputError(e.what());
    }
    exit_code = 0;
  });
}

}  // namespace fleetmpc
