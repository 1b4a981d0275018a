# src: executables and the DDS service layer (service/).
# Scenario maps: wires mapping/ into fleet/ runs (the executable, the service and the tests use it),
# random start/goal pairs in a map (random_goals.hpp); and the --out folder check that `run` and
# the service's `record` share (run_output_dir.hpp).
add_library(fleetmpc_map_scenarios map_scenario.cpp random_goals.cpp run_output_dir.cpp)
target_include_directories(fleetmpc_map_scenarios PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/fleetmpc>)
target_link_libraries(fleetmpc_map_scenarios PUBLIC fleetmpc_mapping fleetmpc_fleet PRIVATE yaml-cpp)
set_target_properties(fleetmpc_map_scenarios PROPERTIES EXPORT_NAME map_scenarios)
add_library(fleetmpc::map_scenarios ALIAS fleetmpc_map_scenarios)

if(FLEETMPC_WITH_DDS)
  add_subdirectory(service)
endif()
add_subdirectory(bridge)

add_executable(fleetmpc fleetmpc_main.cpp map_commands.cpp)
target_include_directories(fleetmpc PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(fleetmpc PRIVATE fleetmpc_map_scenarios $<BUILD_INTERFACE:fleetmpc_core_internal>)
target_link_libraries(fleetmpc PRIVATE fleetmpc_fleet CLI11::CLI11 nlohmann_json::nlohmann_json)
if(FLEETMPC_WITH_DDS)
  target_link_libraries(fleetmpc PRIVATE fleetmpc_service fleetmpc_bridge)
  target_compile_definitions(fleetmpc PRIVATE FLEETMPC_HAVE_DDS=1)
endif()
# The plot script and the configs: installed under share/fleetmpc, found from the executable's
# own path (bin/../share/fleetmpc); these source-tree paths are the fallback for the build tree.
target_compile_definitions(fleetmpc PRIVATE
  FLEETMPC_PLOT_SCRIPT="${PROJECT_SOURCE_DIR}/tools/plot_run.py"
  FLEETMPC_CONFIG_DIR="${PROJECT_SOURCE_DIR}/config"
  FLEETMPC_SHARE_SUBDIR="${CMAKE_INSTALL_DATADIR}/fleetmpc")
