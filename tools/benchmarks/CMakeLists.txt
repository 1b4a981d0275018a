add_executable(fleetmpc_bench_solver bench_solver.cpp)
target_link_libraries(fleetmpc_bench_solver PRIVATE fleetmpc_fleet benchmark::benchmark)
target_compile_definitions(fleetmpc_bench_solver PRIVATE FLEETMPC_CONFIG_DIR="${PROJECT_SOURCE_DIR}/config")

add_executable(fleetmpc_bench_map_term bench_map_term.cpp)
target_link_libraries(fleetmpc_bench_map_term PRIVATE fleetmpc_map_scenarios fleetmpc_core_internal
  benchmark::benchmark)
target_compile_definitions(fleetmpc_bench_map_term PRIVATE FLEETMPC_CONFIG_DIR="${PROJECT_SOURCE_DIR}/config")

# OMPL against the grid search (issue 18): only where Debian's libompl-dev is installed.
find_package(ompl QUIET)
if(ompl_FOUND OR OMPL_FOUND)
  add_executable(fleetmpc_bench_ompl_planning bench_ompl_planning.cpp)
  target_include_directories(fleetmpc_bench_ompl_planning SYSTEM PRIVATE ${OMPL_INCLUDE_DIRS})
  # OMPL_LIBRARIES lists Boost libraries the Debian package does not pull in; libompl itself is
  # enough for the geometric planners.
  find_library(FLEETMPC_OMPL_LIBRARY ompl)
  target_link_libraries(fleetmpc_bench_ompl_planning PRIVATE fleetmpc_map_scenarios ${FLEETMPC_OMPL_LIBRARY})
  target_compile_definitions(fleetmpc_bench_ompl_planning PRIVATE FLEETMPC_CONFIG_DIR="${PROJECT_SOURCE_DIR}/config")
endif()
