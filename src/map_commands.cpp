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
#include "fleetmpc/fleet/runner.hpp"
#include "fleetmpc/mapping/distance_field.hpp"
#include "fleetmpc/mapping/map_spec.hpp"
#include "fleetmpc/mapping/occupancy_map.hpp"
#include "random_goals.hpp"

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

  struct GoalsArgs {
    std::string scenario;
    int pairs = 50;
    unsigned seed = 1;
    bool plan_only = false, allow_fail = false, any_start = false, fleet = false;
  };
  auto goals_args = std::make_shared<GoalsArgs>();
  CLI::App* goals = map->add_subcommand(
      "goals",
      "random start/goal pairs in a scenario's map, seeded: refused when not connected, else "
      "planned and flown by one drone (arrival, time inside occupied voxels, min map distance)");
  goals->add_option("scenario", goals_args->scenario, "scenario YAML with a map: section")
      ->required();
  goals->add_option("--pairs", goals_args->pairs, "pairs to draw")->check(CLI::Range(1, 100000));
  goals->add_option("--seed", goals_args->seed, "random seed");
  goals->add_flag("--plan-only", goals_args->plan_only, "plan, do not fly");
  goals->add_flag("--any-start", goals_args->any_start,
                  "starts anywhere outside the keep-out (default: at the targets' hold clearance)");
  goals->add_flag("--fleet", goals_args->fleet,
                  "rounds (--pairs of them) of the scenario's whole fleet: every drone from its "
                  "start to a random goal, all at once");
  goals->add_flag("--allow-fail", goals_args->allow_fail,
                  "exit 0 even when a pair did not arrive or entered an occupied voxel");
  goals->callback([goals_args, &exit_code] {
    const GoalsArgs& a = *goals_args;
    RandomGoalSettings s;
    s.pairs = a.pairs;
    s.seed = a.seed;
    s.closed_loop = !a.plan_only;
    s.start_hold = !a.any_start;
    if (a.fleet) {
      if (a.plan_only || a.any_start)
        throw InputError(
            "map goals: --fleet flies the scenario's starts: no --plan-only, --any-start");
      const RandomFleetReport f = runRandomFleet(a.scenario, s);
      std::printf(
          "%s: %d rounds of the fleet to random goals (seed %u), keep-out %.2f m, pair "
          "keep-out %.2f m\n",
          f.scenario.c_str(), a.pairs, a.seed, f.keep_out, f.pair_keep_out);
      std::printf("%5s %7s %8s %8s %10s %9s %9s %8s %8s %7s\n", "round", "drones", "arrived",
                  "last s", "t/bound", "min d m", "min sep", "in ms", "plan p99", "replans");
      int drones = 0, arrived = 0;
      long inside = 0;
      double min_d = 1e300, min_sep = 1e300;
      std::vector<double> plan_s, ratio;
      for (std::size_t k = 0; k < f.rounds.size(); ++k) {
        const RandomFleetRound& g = f.rounds[k];
        drones += g.drones;
        arrived += g.arrived;
        inside += g.inside_occupied;
        min_d = std::min(min_d, g.min_map_distance_m);
        min_sep = std::min(min_sep, g.min_separation_m);
        plan_s.insert(plan_s.end(), g.plan_s.begin(), g.plan_s.end());
        ratio.insert(ratio.end(), g.time_over_bound.begin(), g.time_over_bound.end());
        std::printf("%5zu %7d %8d %8.1f %10.2f %9.3f %9.3f %8ld %8.2f %7d\n", k, g.drones,
                    g.arrived, g.last_arrival_s, percentiles(g.time_over_bound).median,
                    g.min_map_distance_m, g.min_separation_m, g.inside_occupied,
                    percentiles(g.plan_s).p99 * 1e3, g.drone_replans);
      }
      const Percentiles p = percentiles(plan_s), t = percentiles(ratio);
      std::printf(
          "fleet: %d of %d drones arrived (%.1f %%), time to goal / (path length / max speed) "
          "median %.2f, p95 %.2f; planning median %.2f ms, p99 %.2f ms (%zu paths); min map "
          "distance %.3f m (keep-out %.2f m), inside occupied %ld ms, min separation %.3f m "
          "(pair keep-out %.2f m)\n",
          arrived, drones, drones ? 100.0 * arrived / drones : 0.0, t.median, t.p95, p.median * 1e3,
          p.p99 * 1e3, plan_s.size(), min_d, f.keep_out, inside, min_sep, f.pair_keep_out);
      exit_code = (arrived == drones && inside == 0) || a.allow_fail ? 0 : 1;
      return;
    }
    const RandomGoalReport r = runRandomGoals(a.scenario, s);
    std::printf("%s: %d random pairs (seed %u), keep-out %.2f m\n", r.scenario.c_str(), a.pairs,
                a.seed, r.keep_out);
    std::printf("%4s %-24s %-24s %7s %7s %6s %8s %8s %8s %9s %8s %6s %7s %6s\n", "pair", "start",
                "goal", "line m", "path m", "detour", "plan ms", "arrived", "time s", "bound s",
                "min d m", "in ms", "end err", "unsafe");
    int refused = 0, arrived = 0, inside = 0, flown = 0, detours = 0;
    double min_d = 1e300;
    std::vector<double> plan_s;
    for (std::size_t k = 0; k < r.runs.size(); ++k) {
      const RandomGoalRun& g = r.runs[k];
      char st[40], gl[40];
      std::snprintf(st, sizeof st, "(%.2f, %.2f, %.2f)", g.start.x(), g.start.y(), g.start.z());
      std::snprintf(gl, sizeof gl, "(%.2f, %.2f, %.2f)", g.goal.x(), g.goal.y(), g.goal.z());
      if (g.refused) {
        ++refused;
        std::printf("%4zu %-24s %-24s refused: %s\n", k, st, gl, g.refusal.c_str());
        continue;
      }
      plan_s.push_back(g.plan_s);
      detours += g.detour;
      if (a.plan_only) {
        std::printf("%4zu %-24s %-24s %7.2f %7.2f %6s %8.2f\n", k, st, gl, g.straight_m, g.path_m,
                    g.detour ? "yes" : "no", g.plan_s * 1e3);
        continue;
      }
      ++flown;
      arrived += g.arrived;
      inside += g.inside_occupied > 0;
      min_d = std::min(min_d, g.min_map_distance_m);
      std::printf("%4zu %-24s %-24s %7.2f %7.2f %6s %8.2f %8s %8.1f %9.1f %8.3f %6ld %7.3f %6d\n",
                  k, st, gl, g.straight_m, g.path_m, g.detour ? "yes" : "no", g.plan_s * 1e3,
                  g.arrived ? "yes" : "NO", g.arrival_s, g.lower_bound_s, g.min_map_distance_m,
                  g.inside_occupied, g.final_error_m, g.plan_unsafe_updates);
    }
    const Percentiles p = percentiles(plan_s);
    std::printf(
        "refused %d (not connected), planned %zu (%d need a detour): planning median %.2f "
        "ms, p99 %.2f ms, max %.2f ms\n",
        refused, plan_s.size(), detours, p.median * 1e3, p.p99 * 1e3, p.max * 1e3);
    if (!a.plan_only) {
      std::printf(
          "flown %d: arrived %d, entered occupied voxels %d, min map distance %.3f m "
          "(keep-out %.2f m)\n",
          flown, arrived, inside, flown ? min_d : 0.0, r.keep_out);
    }
    const bool ok = a.plan_only || (arrived == flown && inside == 0);
    exit_code = ok || a.allow_fail ? 0 : 1;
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
