// libFuzzer target: bytes to an OccupancyMap. OccupancyMap::load reads a file, so the bytes go to
// a temporary .bt and .ot of this process and both loaders run. Any input must give a map or a
// MapError.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "fleetmpc/mapping/occupancy_map.hpp"

namespace {
std::string scratch(const char* ext) {
  const char* dir = std::getenv("TMPDIR");
  return std::string(dir && *dir ? dir : "/tmp") + "/fleetmpc_fuzz_map_" +
         std::to_string(getpid()) + ext;
}

void loadFrom(const std::string& path, const uint8_t* data, size_t size) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) __builtin_trap();
  if (size > 0 && std::fwrite(data, 1, size, f) != size) __builtin_trap();
  std::fclose(f);
  try {
    const fleetmpc::OccupancyMap m = fleetmpc::OccupancyMap::load(path);
    if (!(m.resolution() >= 1e-3 && m.resolution() <= 10.0)) __builtin_trap();
  } catch (const fleetmpc::MapError&) {
  }
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string bt = scratch(".bt"), ot = scratch(".ot");
  loadFrom(bt, data, size);
  loadFrom(ot, data, size);
  return 0;
}
