# src: executables and the DDS service layer (service/).
add_subdirectory(service)
# Scenario maps: wires mapping/ into fleet/ runs (the executable and the tests use it).
add_library(fleetmpc_map_scenarios map_scenario.cpp)
target_include_directories(fleetmpc_map_scenarios PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(fleetmpc_map_scenarios PUBLIC fleetmpc_mapping fleetmpc_fleet PRIVATE yaml-cpp)

add_executable(fleetmpc fleetmpc_main.cpp map_commands.cpp)
target_include_directories(fleetmpc PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(fleetmpc PRIVATE fleetmpc_map_scenarios)
target_link_libraries(fleetmpc PRIVATE fleetmpc_fleet fleetmpc_service CLI11::CLI11 nlohmann_json::nlohmann_json)
target_compile_definitions(fleetmpc PRIVATE
  FLEETMPC_PLOT_SCRIPT="${PROJECT_SOURCE_DIR}/tools/plot_run.py"
  FLEETMPC_CONFIG_DIR="${PROJECT_SOURCE_DIR}/config")
