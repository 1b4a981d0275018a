# fleet: scenarios, the stacked fleet controller, the simulated plant and the closed-loop runner.
add_library(fleetmpc_fleet
  src/scenario.cpp
  src/plant.cpp
  src/pair_costs.cpp
  src/arena.cpp
  src/braking.cpp
  src/plan_check.cpp
  src/controller.cpp
  src/runner.cpp)
target_include_directories(fleetmpc_fleet PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(fleetmpc_fleet PUBLIC fleetmpc_core PRIVATE yaml-cpp nlohmann_json::nlohmann_json
  $<BUILD_INTERFACE:fleetmpc_core_internal>)
set_target_properties(fleetmpc_fleet PROPERTIES EXPORT_NAME fleet)
add_library(fleetmpc::fleet ALIAS fleetmpc_fleet)
