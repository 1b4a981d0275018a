// libFuzzer target: scenario YAML text to a Scenario (parseScenario, with its validation).
// Any input must give a Scenario or a ConfigError; an accepted one must respect the ranges.
#include <cstddef>
#include <cstdint>
#include <string>

#include "fleetmpc/fleet/scenario.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const fleetmpc::Scenario sc = fleetmpc::parseScenario(text, "fuzz.yaml");
    const fleetmpc::SolverSettings& s = sc.solver;
    if (s.stages < 1 || s.stages > 200 || !(s.horizon > 0.0 && s.horizon <= 10.0) || s.kmax < 1 ||
        s.kmax > 100 || sc.drones.empty()) {
      __builtin_trap();  // accepted outside the documented ranges
    }
  } catch (const fleetmpc::ConfigError&) {
  }
  return 0;
}
