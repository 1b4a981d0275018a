# src: executables and the DDS service layer (service/).
add_subdirectory(service)
add_executable(fleetmpc fleetmpc_main.cpp map_commands.cpp)
target_include_directories(fleetmpc PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(fleetmpc PRIVATE fleetmpc_mapping)
target_link_libraries(fleetmpc PRIVATE fleetmpc_fleet fleetmpc_service CLI11::CLI11 nlohmann_json::nlohmann_json)
target_compile_definitions(fleetmpc PRIVATE
  FLEETMPC_PLOT_SCRIPT="${PROJECT_SOURCE_DIR}/tools/plot_run.py"
  FLEETMPC_CONFIG_DIR="${PROJECT_SOURCE_DIR}/config")
