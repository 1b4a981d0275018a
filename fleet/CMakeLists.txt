# fleet: scenarios, the stacked fleet controller, the simulated plant and the closed-loop runner.
add_library(fleetmpc_fleet
  src/scenario.cpp
  src/plant.cpp
  src/pair_costs.cpp
  src/arena.cpp
  src/braking.cpp
  src/controller.cpp
  src/runner.cpp)
target_include_directories(fleetmpc_fleet PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(fleetmpc_fleet PUBLIC fleetmpc_core PRIVATE yaml-cpp nlohmann_json::nlohmann_json)
