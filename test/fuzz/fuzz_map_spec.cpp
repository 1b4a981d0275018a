// libFuzzer target: map spec YAML to a MapSpec (loadMapSpec reads a file: the bytes go to a
// temporary .yaml of this process). Small accepted specs are also built (makeMap). Any input must
// give a spec or a MapError.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "fleetmpc/mapping/map_spec.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string path = [] {
    const char* dir = std::getenv("TMPDIR");
    return std::string(dir && *dir ? dir : "/tmp") + "/fleetmpc_fuzz_spec_" +
           std::to_string(getpid()) + ".yaml";
  }();
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) __builtin_trap();
  if (size > 0 && std::fwrite(data, 1, size, f) != size) __builtin_trap();
  std::fclose(f);
  try {
    const fleetmpc::MapSpec spec = fleetmpc::loadMapSpec(path);
    if (!(spec.resolution >= 1e-3 && spec.resolution <= 10.0)) __builtin_trap();
    // Build it when it is small (a fuzzer's second is worth more than a big map).
    const fleetmpc::Vec3 extent = (spec.bounds.max - spec.bounds.min) / spec.resolution;
    if (extent.prod() < 2e4 && spec.shapes.size() <= 16) fleetmpc::makeMap(spec, path);
  } catch (const fleetmpc::MapError&) {
  }
  return 0;
}
