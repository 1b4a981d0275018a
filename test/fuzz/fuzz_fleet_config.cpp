// libFuzzer target: FLEET.yaml text to a FleetConfig (parseFleetConfig: the scenario and the
// service: section). Any input must give a configuration or a ConfigError.
#include <cstddef>
#include <cstdint>
#include <string>

#include "service_config.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const fleetmpc::service::FleetConfig c = fleetmpc::service::parseFleetConfig(text, "fuzz.yaml");
    const fleetmpc::service::ServiceSettings& s = c.service;
    if (!(s.watchdog > 0.0 && s.watchdog <= 5.0) || s.topic_prefix.empty() ||
        s.topic_prefix.size() > 64 || !(s.state_timeout >= s.stale_after) ||
        c.scenario.drones.size() > 64) {
      __builtin_trap();  // accepted outside the documented ranges
    }
  } catch (const fleetmpc::ConfigError&) {
  }
  return 0;
}
